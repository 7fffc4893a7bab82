"""``armlaws simulate --html/--meshcat`` and ``armlaws view``: files, and one-line errors."""

from __future__ import annotations

import socket

import pytest

from armlaws.lab.cli import main


def _run(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse refuses an option's value itself, with status 2
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_html_writes_a_small_replay(tmp_path, capsys):
    html = tmp_path / "run.html"
    code, out, err = _run(capsys, "simulate", "--duration", "1", "--out", str(tmp_path / "o"),
                          "--html", str(html))
    assert code == 0, err
    assert (tmp_path / "o" / "trajectory.csv").is_file()
    assert f"wrote {html}" in out
    text = html.read_text()
    assert html.stat().st_size < 2_000_000
    assert text.count("/meshcat/arm/visuals/") == 0  # commands are packed, not plain text
    assert "armlawsCommands" in text and "law pd, step reference, 1 s simulated" in text


def test_meshcat_on_a_taken_port_says_why_in_one_line_after_writing_the_files(tmp_path, capsys):
    out_dir = tmp_path / "o"
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        code, out, err = _run(capsys, "simulate", "--duration", "0.5", "--out", str(out_dir), "--joint-limits",
                              "off", "--collisions", "off", "--meshcat", "--meshcat-port", str(port),
                              "--meshcat-hold", "0")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0] == (f"armlaws simulate: error: cannot serve on 127.0.0.1:{port}: "
                        "Address already in use")
    for name in ("trajectory.csv", "metrics.json", "response.png"):
        assert (out_dir / name).is_file()


@pytest.mark.parametrize("argv, message", [
    (["view", "--q", "1,2", "--html", "x.html"],
     "armlaws view: error: --q has 2 values; expected 1 or 4 (waist, shoulder, elbow, "
     "wrist_pitch) [rad]"),
    (["simulate", "--duration", "0.1", "--meshcat-speed", "0", "--meshcat-hold", "0"],
     "armlaws simulate: error: argument --meshcat-speed: '0' must be a finite number > 0 (1 = real time)"),
    (["simulate", "--duration", "0.1", "--meshcat-speed", "nan", "--meshcat-hold", "0"],
     "armlaws simulate: error: argument --meshcat-speed: 'nan' must be a finite number > 0 (1 = real time)"),
    (["simulate", "--duration", "0.1", "--meshcat-port", "0", "--meshcat-hold", "0"],
     "armlaws simulate: error: argument --meshcat-port: '0' must be a port number in 1..65535"),
    (["view", "--meshcat-hold", "inf"],
     "armlaws view: error: argument --meshcat-hold: 'inf' must be a finite number >= 0"),
])
def test_bad_view_options_are_one_line(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = _run(capsys, *argv)
    assert code == 2
    assert err.strip() == message
    assert list(tmp_path.iterdir()) == []  # refused before the run: nothing written


def test_view_html_shows_the_model_at_q(tmp_path, capsys):
    import base64
    import re

    import umsgpack

    html = tmp_path / "view.html"
    code, out, err = _run(capsys, "view", "--q", "0.2,0.4,-0.3,0.1", "--html", str(html))
    assert code == 0, err
    packed = re.findall(r'^"([A-Za-z0-9+/=]+)",?$', html.read_text(), flags=re.M)
    commands = [umsgpack.unpackb(base64.b64decode(c)) for c in packed]
    objects = [c["path"] for c in commands if c["type"] == "set_object"]
    assert sorted(p for p in objects if p.startswith("/meshcat/arm/")) == sorted(
        f"/meshcat/arm/visuals/{n}_0" for n in
        ("base_link", "body", "upper_arm", "forearm", "wrist", "hand", "gripper"))
    assert not [p for p in objects if "ghost" in p]  # a still view has no reference
    assert "ed7220c at q = [0.2, 0.4, -0.3, 0.1] rad" in html.read_text()

"""The runtime: a law closing the loop on a device in wall-clock time, at the control period.

Per period k, at the absolute deadline ``t_start + k T`` on the monotonic clock (sleep, then
spin the last ``spin`` seconds, so the wake-up is not left to the scheduler's timer slack):

1. ``device.read()``: the encoder counts, to angles by the calibration;
2. the controller stack (``armlaws.ctrl.stack.ControllerStack``, the one ``simulate`` steps):
   its estimator on the device's time stamps gives ``q_hat``, ``v_hat`` (``estimate``; ``coast``
   when no reading came), which the supervisor checks; its law gives ``u_c`` (``decide``), and
   eq. (10) and the command kind turn it into what the device takes (``torque_for``): a torque,
   a voltage through the inverse motor model, or a set-point, as ``simulate --command`` does;
3. the supervisor clips the command into the limits, then ``device.write()``;
4. with a gripper (``gripper``: its opening over time, e.g. a pick-and-place task's schedule),
   the opening at the period's instant, checked by the supervisor (``Supervisor.grip``), then
   ``device.write_grip()``: the protocol's GRIP channel (``armlaws.hw.protocol``).

Recorded per period: the wake-up lateness, the read, compute and write times, and whether the
period's work ended after the next deadline (a missed deadline). The garbage collector is frozen
and disabled during the run (``armlaws.hw.realtime.collector_paused``), so no collection lands in
a period. A limit violation, a device
error, too many missed deadlines, Ctrl-C or SIGTERM stop the run: the device is sent its safe
command (zero torque, or hold its position) and disabled, and the run returns with its exit
status (``EXIT_STATUSES``) and what was logged up to then.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from armlaws.core import exits, stops
from armlaws.core.caps import check_samples
from armlaws.core.errors import ConfigError
from armlaws.core.fields import Integer, Number, Settings, setting
from armlaws.ctrl.commands.registry import kind as command_kind
from armlaws.hw.device import DeviceError
from armlaws.hw.realtime import WallClock, collector_paused, raise_priority, sleep_until
from armlaws.hw.supervisor import DeadlineBudget, LimitViolation
from armlaws.sim.trajectory import Trajectory

EXIT_DONE, EXIT_BAD_INPUT, EXIT_LIMIT, EXIT_DEVICE, EXIT_DEADLINE = (exits.DONE, exits.BAD_INPUT, exits.LIMIT,
                                                                 exits.DEVICE, exits.DEADLINE)
EXIT_INTERRUPTED, EXIT_TERMINATED, EXIT_HANGUP = exits.INTERRUPTED, exits.TERMINATED, exits.HANGUP
# the statuses a run on a device ends with (``armlaws.core.exits``' table)
EXIT_STATUSES = {status: exits.MEANINGS[status] for status in (EXIT_DONE, EXIT_BAD_INPUT, EXIT_LIMIT, EXIT_DEVICE,
                                                                EXIT_DEADLINE, EXIT_HANGUP, EXIT_INTERRUPTED,
                                                                EXIT_TERMINATED)}
DEVICE_TIME_WRAP = 2.0**32 * 1e-6  # [s] the protocol's uint32 microsecond clock


@dataclass(frozen=True)
class RuntimeSettings(Settings):
    """How the runtime keeps time."""

    spin: float = setting(3e-4, unit="s", check=Number(lo=0.0, hi=0.01), flag="--spin",
                          help="busy-wait this long before each deadline instead of sleeping (default 0.0003)")
    priority: int = setting(10, unit="1", check=Integer(lo=0, hi=99), flag="--priority",
                            help="SCHED_FIFO priority of the loop while it runs, if granted (0: the normal "
                                 "scheduler; default 10)")
    lead: float = setting(0.001, unit="s", check=Number(lo=0.0, hi=10.0),
                          help="the first deadline comes this long after the device is enabled (at most one "
                               "period: the device's watchdog expects a command within 3)")


@dataclass
class DeviceRun:
    """A finished (or stopped) run on a device."""

    trajectory: Trajectory
    timing: dict
    status: int
    reason: str | None
    wall_time: float  # [s]
    q0: np.ndarray
    stopped_at: float = 0.0  # [s] time.monotonic() when the loop ended (before the safe stop)
    counters: dict = field(default_factory=dict)
    supervisor: dict = field(default_factory=dict)
    device_time: np.ndarray | None = None  # [s] per period, the device's clock at its sample (unwrapped)
    opening: np.ndarray | None = None  # [m] per period, the gripper's measured opening (a run with a gripper)


def _percentiles(x: np.ndarray) -> dict:
    if x.size == 0:
        return {"p50": None, "p99": None, "max": None}
    p50, p99 = np.percentile(x, [50.0, 99.0])
    return {"p50": float(p50) * 1e6, "p99": float(p99) * 1e6, "max": float(np.max(x)) * 1e6}


def timing_summary(period: float, lateness, read, compute, write, missed, wall: float, fresh=None) -> dict:
    """The timing of a run: per period arrays [s] -> figures [us] and counts (``timing.json``)."""
    n = len(lateness)
    # periods per second between the first and the last wake-up
    span = (n - 1) * period + float(lateness[-1] - lateness[0]) if n > 1 else 0.0
    return {
        "control_period_s": period,
        "periods": n,
        "wall_s": wall,
        "deadline_misses": int(np.sum(missed)),
        "missed_share": float(np.mean(missed)) if n else None,
        "periods_without_reading": int(n - np.sum(fresh)) if fresh is not None else 0,
        "achieved_rate_hz": (n - 1) / span if span > 0 else None,
        "lateness_us": _percentiles(np.asarray(lateness)),
        "read_us": _percentiles(np.asarray(read)),
        "compute_us": _percentiles(np.asarray(compute)),
        "write_us": _percentiles(np.asarray(write)),
        "per_period": {"lateness_s": list(map(float, lateness)), "read_s": list(map(float, read)),
                       "compute_s": list(map(float, compute)), "write_s": list(map(float, write)),
                       "missed": [int(m) for m in missed],
                       "fresh": [int(f) for f in (np.ones(n, bool) if fresh is None else fresh)]},
    }


def run(device, stack, reference, duration: float, period: float, supervisor, calibration, *,
        kind: str = "torque", settings: RuntimeSettings = RuntimeSettings(), joint_names=None,
        clock=None, gripper=None) -> DeviceRun:
    """Run ``controller`` on ``device`` for ``duration`` [s] at ``period`` [s] (module docstring).

    Parameters
    ----------
    device : armlaws.hw.device.Device
        Connected here, closed before returning.
    stack : armlaws.ctrl.stack.ControllerStack
        The controller stack, with an estimator (a device reports counts) and the command kind
        ``kind`` (built by ``armlaws.lab.sensing.controller_stack``, as ``simulate``'s is).
    reference : armlaws.sim.references.base.Reference
        Sampled at the control instants from the device's first reading.
    supervisor : armlaws.hw.supervisor.Supervisor
    calibration : armlaws.hw.calibration.Calibration
    kind : str
        The command kind (``COMMAND_KINDS``) the stack produces and the device is sent.
    clock : object, optional
        ``now()`` [s] and ``sleep_until(deadline, spin)``: ``armlaws.hw.realtime.WallClock`` (the
        default), or a ``VirtualClock`` shared with an in-process device for deterministic runs.
    gripper : callable, optional
        ``gripper(t)``: the gripper's opening [m] at the run's time t [s], sent every period
        (module docstring); the device must have a gripper (DeviceError, status 5, if it has none).

    Returns
    -------
    DeviceRun
        Its ``status`` is one of ``EXIT_STATUSES``; a stop still returns the log up to then.
        Only a device that cannot be connected raises (DeviceError).
    """
    n = check_samples(duration, period)
    if getattr(stack, "estimator", None) is None:
        raise ConfigError("a run on a device needs a controller stack with an estimator: a device reports counts")
    sent_kind = command_kind(kind)
    made = None if stack.command is None else type(stack.command)
    if made is not (None if sent_kind.sends_torque else sent_kind):
        raise ConfigError(f"the controller stack makes {'torque' if made is None else made.name} commands, "
                          f"the run sends {kind}")
    names = list(joint_names or calibration.joint_names)
    device.connect()
    try:
        return _run(device, stack, reference, n, period, supervisor, calibration, sent_kind, settings, names,
                    clock or WallClock(), gripper)
    finally:
        device.close()


def _run(device, stack, reference, n, period, supervisor, calibration, kind, settings, names, timer, gripper):
    nv = len(names)
    first = device.read()
    q0 = calibration.to_q(first.counts)
    t_log = np.arange(n) * period
    q_ref = reference.sample(t_log, q0)
    log_q, log_v, log_tau, log_u = (np.zeros((n, nv)) for _ in range(4))
    lateness, read_t, compute_t, write_t = (np.zeros(n) for _ in range(4))
    missed = np.zeros(n, dtype=bool)
    fresh = np.zeros(n, dtype=bool)  # a reading came this period
    device_time = np.full(n, np.nan)  # [s] the device's clock at the period's sample
    opening = np.full(n, np.nan) if gripper is not None else None  # [m] the gripper's measured opening
    stack.reset(q0, np.zeros(nv))
    supervisor.reset()
    last_counts = np.asarray(first.counts)
    status, reason, k_done = EXIT_DONE, None, 0
    clock = timer.now
    spin = settings.spin
    wrap, last_dev = 0.0, None
    with collector_paused():  # no collection lands in a period
        scheduler, restore = raise_priority(settings.priority)
        start = clock()
        try:
            with stops.on_signals():
                device.enable(period)
                if gripper is not None and not device.has_gripper():
                    raise DeviceError(f"{device.name} has no gripper channel (protocol version 3's GRIP); "
                                      "the run drives a gripper")
                t_start = clock() + min(settings.lead, period)
                start = t_start
                for k in range(n):
                    deadline = t_start + k * period
                    timer.sleep_until(deadline, spin)
                    wake = clock()
                    sample = device.read()
                    t_read = clock()
                    t = k * period
                    supervisor.sample(t, sample)
                    if sample.fresh:
                        last_counts = sample.counts
                        if sample.device_time is None:
                            t_meas = sample.host_time - t_start
                        else:
                            if last_dev is not None and sample.device_time < last_dev:
                                wrap += DEVICE_TIME_WRAP
                            elif sample.device_time == last_dev:
                                raise DeviceError(f"{device.name}: two fresh samples with the same device time "
                                                  f"({sample.device_time:.6f} s): its clock does not run")
                            last_dev = sample.device_time
                            t_meas = sample.device_time + wrap
                        q_hat, v_hat = stack.estimate(t_meas, calibration.to_q(sample.counts))
                    else:  # no reading this period: the estimate moves on at its last velocity
                        q_hat, v_hat = stack.coast(period)
                    supervisor.state(t, q_hat, v_hat)
                    u = stack.decide(t, q_hat, v_hat, q_ref[k])
                    sent = supervisor.command(t, stack.torque_for(q_hat, v_hat, u))
                    t_compute = clock()
                    device.write(sent)
                    if gripper is not None:
                        device.write_grip(supervisor.grip(t, gripper(t)))
                        opening[k] = np.nan if sample.opening is None else sample.opening
                    t_end = clock()
                    log_q[k], log_v[k], log_u[k] = q_hat, v_hat, u
                    # [N m] the torque sent, or eq. (10)'s torque the volts or set-point were made of
                    log_tau[k] = sent.values if kind.sends_torque else stack.last_torque
                    lateness[k], read_t[k] = wake - deadline, t_read - wake
                    compute_t[k], write_t[k] = t_compute - t_read, t_end - t_compute
                    missed[k] = t_end > deadline + period
                    fresh[k] = sample.fresh
                    device_time[k] = np.nan if last_dev is None else last_dev + wrap
                    k_done = k + 1
                    supervisor.deadline(t, bool(missed[k]))
        except (LimitViolation, DeadlineBudget, DeviceError) as exc:
            status, reason = exc.exit_status, str(exc)
        except stops.Stopped as exc:  # SIGTERM, SIGHUP: the device stopped safely, the log kept
            status, reason = stops.exit_status(exc), f"stopped by {exc}"
        except KeyboardInterrupt:
            status, reason = EXIT_INTERRUPTED, "interrupted (Ctrl-C)"
        finally:
            stopped_at = clock()
            # the end of a run is a stop too: zero torque or hold, then disable, still at the loop's priority
            # (back under the normal scheduler a loaded machine can keep the process waiting for milliseconds)
            _safe_stop(device, kind.name, last_counts)
            restore()
    wall = stopped_at - start
    trajectory = Trajectory(names, t_log[:k_done], q_ref[:k_done], log_q[:k_done], log_v[:k_done],
                            log_tau[:k_done], log_u[:k_done])
    timing = timing_summary(period, lateness[:k_done], read_t[:k_done], compute_t[:k_done], write_t[:k_done],
                            missed[:k_done], wall, fresh[:k_done])
    timing["scheduler"] = scheduler
    return DeviceRun(trajectory, timing, status, reason, wall, q0, stopped_at, device.counters(), supervisor.summary(),
                     device_time[:k_done], None if opening is None else opening[:k_done])


def _safe_stop(device, kind, last_counts) -> None:
    """The safe command, then disable; a dead link is left to the device's watchdog."""
    try:
        device.write(device.safe_command(kind, last_counts))
    except DeviceError:
        pass
    try:
        device.disable()
    except DeviceError:
        pass


def dry_run(device, calibration, seconds: float = 1.0, period: float = 0.005) -> dict:
    """Connect, read for ``seconds`` [s] every ``period`` [s], command nothing: the state and rate.

    Returns ``{"q_rad", "counts", "status", "reads", "rate_hz", "read_us"}``.
    """
    device.connect()
    try:
        times, sample = [], None
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < seconds:
            sleep_until(t0 + k * period)
            begin = time.monotonic()
            sample = device.read()
            if sample.fresh:
                times.append(time.monotonic() - begin)
            k += 1
        wall = time.monotonic() - t0
    finally:
        device.close()
    return {"q_rad": calibration.to_q(sample.counts).tolist(), "counts": np.asarray(sample.counts).tolist(),
            "status": int(sample.status), "reads": len(times), "rate_hz": len(times) / wall,
            "read_us": _percentiles(np.asarray(times))}

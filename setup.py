"""The one compiled part of armlaws: the physics step of ``sim/_advance.cpp``.

Everything else is declared in pyproject.toml. The extension compiles against the headers and
libraries of the ``libpinocchio``, ``cmeel-boost`` and ``cmeel-eigen`` distributions that
pyproject's build requirements install into the build environment (a C++17 compiler is the
only system requirement). It is optional: without a compiler, or without those headers, the
package installs without it and the loop runs its Python stepper (``armlaws.sim.compiled``
says which one runs, and why).
"""

from __future__ import annotations

import sys
from importlib import metadata
from pathlib import Path

from setuptools import Extension, setup

# Pinocchio's CMake targets (pinocchio_default's INTERFACE_COMPILE_DEFINITIONS): the same
# definitions, so that the extension sees the same Model and Data types as the library.
PINOCCHIO_DEFINES = [
    ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
    ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
]


def _located(dist: str, suffix: str) -> Path | None:
    """The folder that holds ``suffix`` in the installed distribution ``dist``, or None."""
    try:
        files = metadata.files(dist) or []
    except metadata.PackageNotFoundError:
        return None
    for file in files:
        name = str(file)
        if name.endswith(suffix):
            path = Path(file.locate())
            return Path(str(path)[: -len(suffix)].rstrip("/"))
    return None


def _extensions() -> list[Extension]:
    boost_python = f"boost_python{sys.version_info.major}{sys.version_info.minor}"
    found = {
        "Pinocchio headers (libpinocchio)": _located("libpinocchio", "pinocchio/config.hpp"),
        "Pinocchio library (libpinocchio)": _located("libpinocchio", "libpinocchio_default.so"),
        "Boost.Python headers (cmeel-boost)": _located("cmeel-boost", "boost/python.hpp"),
        "Boost.Python library (cmeel-boost)": _located("cmeel-boost", f"lib{boost_python}.so"),
        "Eigen headers (cmeel-eigen)": _located("cmeel-eigen", "Eigen/Core"),
    }
    missing = [what for what, where in found.items() if where is None]
    if missing:
        print(f"armlaws: building without the compiled physics step: no {', '.join(missing)} "
              "in the build environment", file=sys.stderr)
        return []
    includes = sorted({str(p) for what, p in found.items() if "headers" in what})
    libraries = sorted({str(p) for what, p in found.items() if "library" in what})
    return [Extension(
        "armlaws.sim._advance",
        sources=["sim/_advance.cpp"],
        include_dirs=includes,
        library_dirs=libraries,
        libraries=["pinocchio_default", boost_python],
        define_macros=PINOCCHIO_DEFINES,
        # after Python's own flags: -g0 drops the debug information its -g adds (the file is
        # 29 kB without it, 2.9 MB with); -ffp-contract=off keeps every multiply and add apart
        # (no fused multiply-add where the CPU has one), as numpy computes them: the compiled
        # step and the Python stepper agree bit for bit on any machine; -O3, the step's RNEA and
        # ABA flattened (sim/_advance.cpp) and GCC's inlining limits raised inline Pinocchio's
        # small spatial-algebra functions (Inertia * Motion, the motion and force actions, also
        # inside the joint visitors that flatten cannot reach), which changes no rounding
        extra_compile_args=["-std=c++17", "-O3", "-g0", "-fvisibility=hidden", "-ffp-contract=off",
                            "--param", "max-inline-insns-single=2000", "--param", "max-inline-insns-auto=400",
                            "--param", "inline-unit-growth=400", "--param", "large-function-growth=800"],
        # installed: armlaws/sim/ beside cmeel.prefix/lib in site-packages; importing pinocchio
        # first (armlaws.sim.compiled does) has loaded both libraries in any case
        runtime_library_dirs=["$ORIGIN/../../cmeel.prefix/lib"],
        optional=True,
        language="c++",
    )]


setup(ext_modules=_extensions())

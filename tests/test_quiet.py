"""Small habits: importing excav_gym and making/stepping an env print nothing (PyBullet's
"build time" banner and its ``argv[0]=`` line on connect are silenced)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_import_and_make_print_nothing():
    r = _run("import excav_gym, gymnasium as gym\n"
             "e = gym.make('ExcavGym/UR5Dig-v0')\n"
             "e.reset(seed=0)\n"
             "e.step(e.action_space.sample())\n"
             "e.close()\n"
             "import pybullet\n")
    assert r.returncode == 0, r.stderr
    assert r.stdout == "" and r.stderr == "", (r.stdout, r.stderr)


def test_what_is_printed_afterwards_still_shows():
    r = _run("import sys\n"
             "from excav_gym.bullet_sim import _silenced\n"
             "print('before', flush=True)\n"
             "with _silenced():\n"
             "    print('hidden')\n"
             "    sys.stderr.write('hidden too\\n')\n"
             "    import os; os.write(1, b'raw hidden\\n')\n"
             "print('after')\n"
             "sys.stderr.write('err after\\n')\n")
    assert r.returncode == 0, r.stderr
    assert r.stdout == "before\nafter\n" and r.stderr == "err after\n", (r.stdout, r.stderr)


def test_the_banner_exists_without_the_silencer():
    """The test above could not fail if PyBullet printed nothing anyway."""
    r = _run("import pybullet; pybullet.connect(pybullet.DIRECT)")
    assert "build time" in r.stdout + r.stderr


def test_ids_register_whichever_is_imported_first():
    """``import excav_gym`` alone does not load gymnasium (the planner's command line stays
    fast); the ids are registered once gymnasium is imported, before or after."""
    code = (
        "import sys, excav_gym\n"
        "assert 'gymnasium' not in sys.modules, 'excav_gym imported gymnasium'\n"
        "import gymnasium as gym\n"
        "assert 'ExcavGym/UR5Dig-v0' in gym.registry and 'ExcavGym/UR5Trench-v0' in gym.registry\n"
        "import planners.one_stage\n"
        "print('ok')\n"
    )
    done = _run(code)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
    done = _run("import gymnasium as gym, excav_gym\n"
                "assert 'ExcavGym/UR5Dig-v0' in gym.registry\nprint('ok')\n")
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr

"""Where compiled kernels are cached: one folder per checkout, one per source digest in it.

A checkout's older digest folders go when a new one is made; another checkout's, and a user's
own ``NUMBA_CACHE_DIR``, are never touched; ``make clean`` removes this checkout's folder only.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from quadfield import _jit_cache

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "src" / "quadfield"


def _env(cache_home: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if "NUMBA_CACHE_DIR" not in k}
    return {**env, "XDG_CACHE_HOME": str(cache_home), **extra}


def cache_dir_of(package_parent: Path, cache_home: Path, **extra: str) -> str:
    """NUMBA_CACHE_DIR after ``import quadfield`` from ``package_parent`` (a fresh process)."""
    code = "import os, quadfield; print(os.environ['NUMBA_CACHE_DIR'])"
    env = _env(cache_home, PYTHONPATH=str(package_parent), **extra)
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.strip()


def test_the_folder_is_keyed_by_checkout_and_source(tmp_path):
    folder = Path(cache_dir_of(PACKAGE.parent, tmp_path))
    key = _jit_cache.checkout_key(PACKAGE)
    assert folder == tmp_path / "quadfield" / key / f"numba-{_jit_cache.source_digest(PACKAGE)}"
    assert folder.is_dir()
    assert (folder.parent / "checkout.txt").read_text() == f"{PACKAGE}\n"


def test_another_checkout_gets_its_own_folder_and_leaves_this_ones(tmp_path):
    """A copy of the package elsewhere (another checkout, the same source) caches apart; a
    new source in it replaces only its own older folder."""
    home = tmp_path / "cache"
    mine = Path(cache_dir_of(PACKAGE.parent, home))
    (mine / "kernel.nbi").write_text("mine")
    other = tmp_path / "other" / "src"
    shutil.copytree(PACKAGE, other / "quadfield", ignore=shutil.ignore_patterns("__pycache__"))
    theirs = Path(cache_dir_of(other, home))
    assert theirs.name == mine.name  # the same source digest
    assert theirs.parent != mine.parent
    assert theirs.parent.name == _jit_cache.checkout_key(other / "quadfield")
    # the copy's source changes: its new folder replaces its old one, and only that
    with open(other / "quadfield" / "sim" / "metrics.py", "a") as f:
        f.write("\n# changed\n")
    newer = Path(cache_dir_of(other, home))
    assert newer.parent == theirs.parent and newer != theirs
    assert sorted(p.name for p in newer.parent.glob("numba-*")) == [newer.name]
    assert (mine / "kernel.nbi").read_text() == "mine"


def test_only_a_new_folder_removes_older_ones(tmp_path):
    """Older digest folders (and anything in them) go when this source's folder is created;
    once it exists, another process of the same source removes nothing."""
    home = tmp_path / "cache"
    checkout = home / "quadfield" / _jit_cache.checkout_key(PACKAGE)
    old = checkout / "numba-0123456789abcdef"
    (old / "sim").mkdir(parents=True)
    (old / "sim" / "loop.nbc").write_text("stale")
    unrelated = checkout / "notes"
    unrelated.mkdir()
    legacy = home / "quadfield" / "numba-fedcba9876543210"  # the layout before checkouts
    legacy.mkdir()
    folder = Path(cache_dir_of(PACKAGE.parent, home))
    assert not old.exists()
    assert unrelated.is_dir() and legacy.is_dir()
    again = checkout / "numba-00000000000000aa"
    again.mkdir()  # made by a process of another source meanwhile
    assert Path(cache_dir_of(PACKAGE.parent, home)) == folder
    assert again.is_dir()


def test_a_users_cache_folder_is_used_and_nothing_is_created(tmp_path):
    home = tmp_path / "cache"
    mine = tmp_path / "mine"
    assert cache_dir_of(PACKAGE.parent, home, NUMBA_CACHE_DIR=str(mine)) == str(mine)
    assert not home.exists()
    assert not mine.exists()  # numba creates it when it first saves


def test_the_script_prints_the_folders_without_the_package(tmp_path):
    """``make clean`` runs the file as a script (nothing installed): it must name the folder
    that importing the package uses."""
    home = tmp_path / "cache"
    script = [sys.executable, str(PACKAGE / "_jit_cache.py")]
    folder = subprocess.run(
        [*script, "--folder"], env=_env(home), capture_output=True, text=True, check=True
    ).stdout.strip()
    checkout = subprocess.run(
        [*script, "--checkout-folder"], env=_env(home), capture_output=True, text=True, check=True
    ).stdout.strip()
    assert folder == cache_dir_of(PACKAGE.parent, home)
    assert checkout == str(Path(folder).parent)
    users = subprocess.run(
        [*script, "--folder"],
        env=_env(home, NUMBA_CACHE_DIR="/elsewhere"),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert users == "/elsewhere"
    bad = subprocess.run([*script, "--all"], env=_env(home), capture_output=True, text=True)
    assert bad.returncode == 2 and "usage" in bad.stderr


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_make_clean_removes_this_checkouts_folder_only(tmp_path):
    """The Makefile's clean target, run in a copy of the checkout's Makefile and cache module
    (so that this checkout's outputs and kernels stay)."""
    checkout = tmp_path / "checkout"
    (checkout / "src" / "quadfield").mkdir(parents=True)
    shutil.copy(ROOT / "Makefile", checkout / "Makefile")
    shutil.copy(PACKAGE / "_jit_cache.py", checkout / "src" / "quadfield" / "_jit_cache.py")
    (checkout / "out").mkdir()
    home = tmp_path / "cache"
    base = home / "quadfield"
    own = base / _jit_cache.checkout_key(checkout / "src" / "quadfield")
    (own / "numba-0123456789abcdef").mkdir(parents=True)
    others = base / _jit_cache.checkout_key(PACKAGE)
    (others / "numba-0123456789abcdef").mkdir(parents=True)
    legacy = base / "numba-fedcba9876543210"
    legacy.mkdir()
    proc = subprocess.run(
        ["make", "-C", str(checkout), "clean", f"PYTHON={sys.executable}"],
        env=_env(home),
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert not own.exists()
    assert not (checkout / "out").exists()
    assert (others / "numba-0123456789abcdef").is_dir()
    assert legacy.is_dir()
    assert f"rm -rf {own}" in proc.stdout

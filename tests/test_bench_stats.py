"""The benchmarks' shared statistics: the CPU time a virtual machine's host took meanwhile."""

from __future__ import annotations

from pathlib import Path

from app.bench.stats import StolenTime


def _stat(path: Path, user: int, idle: int, steal: int) -> None:
    # the first line of Linux's /proc/stat: user nice system idle iowait irq softirq steal ...
    path.write_text(f"cpu  {user} 0 10 {idle} 0 0 0 {steal} 0 0\ncpu0 1 2 3 4 5 6 7 8 0 0\n")


def test_stolen_share_is_the_steal_column_over_all_time(tmp_path: Path) -> None:
    stat = tmp_path / "stat"
    _stat(stat, user=1000, idle=5000, steal=100)
    stolen = StolenTime(stat).start()
    _stat(stat, user=1300, idle=5500, steal=300)  # 300 + 500 + 200 ticks pass, 200 stolen
    share = stolen.share()
    assert share is not None and abs(share - 0.2) < 1e-9


def test_stolen_share_is_unknown_without_a_steal_column(tmp_path: Path) -> None:
    stat = tmp_path / "stat"
    stat.write_text("cpu  1 2 3 4\n")  # an old kernel's four columns
    assert StolenTime(stat).start().share() is None
    assert StolenTime(tmp_path / "missing").start().share() is None
    _stat(stat, user=1, idle=1, steal=0)
    assert StolenTime(stat).share() is None  # never started

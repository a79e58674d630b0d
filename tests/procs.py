"""Process helpers shared by the tests that start real processes (campaign pools, Ray)."""

from __future__ import annotations

from pathlib import Path


def session_pids(sid: int) -> list[int]:
    """Live processes whose session id is ``sid`` (the ones a test started in its own session)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                pids.append(int(d.name))
    return pids

"""The README stays current: every config key documented, and CI runs the README's commands."""

import re
from pathlib import Path

from yoyo.config import describe_keys

ROOT = Path(__file__).resolve().parents[1]


def test_every_config_key_is_in_the_readme():
    text = (ROOT / "README.md").read_text()
    missing = [key for key, _, _ in describe_keys() if f"`{key}`" not in text]
    assert not missing, f"README lacks config keys: {missing}"


def test_ci_runs_the_readme_commands():
    readme = (ROOT / "README.md").read_text().splitlines()
    block = readme[readme.index("```bash") + 1:readme.index("```bash") + 3]
    setup = {re.split(r"\s+&&\s+", line)[0].strip() for line in block}
    tests = re.split(r"\s+&&\s+", block[1])[1].split("#")[0].strip()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert len(setup) == 1 and next(iter(setup)) in ci
    assert tests in ci

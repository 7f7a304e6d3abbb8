"""The install split of the two commands and the package metadata (Makefile, pyproject.toml)."""

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent


def _rule(target: str) -> tuple[str, list[str]]:
    """The prerequisites and recipe lines of ``target`` in the Makefile."""
    text = (ROOT / "Makefile").read_text()
    match = re.search(rf"^{re.escape(target)}:(.*)\n((?:\t.*\n)*)", text, flags=re.M)
    assert match, target
    return match.group(1).strip(), [line.strip() for line in match.group(2).splitlines()]


def test_make_reproduce_installs_the_runtime_dependencies_only():
    prerequisites, recipe = _rule("reproduce")
    assert prerequisites == "$(RUNTIME)"
    assert recipe == ['R50LIB_MAKE_COMMAND="make reproduce" $(BIN)/python -m r50lib reproduce '
                      '$(ARGS)']
    _, install = _rule("$(RUNTIME)")
    assert "$(BIN)/python -m pip install --quiet -e . -c $(LOCK)" in install


def test_make_test_installs_the_test_extra():
    assert _rule("test")[0] == "lint" and _rule("lint")[0] == "$(TESTING)"
    _, install = _rule("$(TESTING)")
    assert '$(BIN)/python -m pip install --quiet -e ".[test]" -c $(LOCK)' in install


def _pins(name: str) -> dict[str, Version]:
    lines = (ROOT / "requirements" / name).read_text().splitlines()
    pins = [Requirement(line) for line in lines if line.strip() and not line.startswith("#")]
    assert all(len(r.specifier) == 1 and next(iter(r.specifier)).operator == "==" for r in pins)
    return {canonicalize_name(r.name): Version(next(iter(r.specifier)).version) for r in pins}


def _minor(version: Version) -> tuple[int, int]:
    return (*version.release, 0)[:2]


def _declared() -> list[Requirement]:
    """Every requirement of pyproject.toml: the dependencies and the extras' own."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = [r for group in meta["optional-dependencies"].values() for r in group]
    return [r for r in map(Requirement, meta["dependencies"] + extras) if r.name != "r50lib"]


def test_the_lock_pins_every_requirement_within_its_range():
    lock = _pins("lock.txt")
    for requirement in _declared():
        name = canonicalize_name(requirement.name)
        assert name in lock, f"{name} is not in requirements/lock.txt: run make lock"
        assert requirement.specifier.contains(lock[name]), (name, lock[name], requirement.specifier)


def test_the_oldest_constraints_are_the_lower_bounds_of_pyproject():
    # make test-oldest installs these: the lower bounds the suite is shown to pass on.
    oldest = _pins("oldest.txt")
    for requirement in _declared():
        lower = [s for s in requirement.specifier if s.operator == ">="]
        assert len(lower) == 1, f"{requirement} has no lower bound"
        name = canonicalize_name(requirement.name)
        if name in ("ruff", "pytest-xdist"):    # tools, not what the results depend on
            continue
        assert _minor(oldest.get(name, Version("0"))) == _minor(Version(lower[0].version)), (
            f"{name}: requirements/oldest.txt has {oldest.get(name)}, pyproject.toml says {lower[0]}")


def test_the_license_is_an_spdx_expression():
    # license = { text = ... } printed three deprecation boxes on install
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["license"] == "MIT"
    assert "setuptools>=77" in meta["build-system"]["requires"]   # PEP 639 support
    assert "test" in meta["project"]["optional-dependencies"]

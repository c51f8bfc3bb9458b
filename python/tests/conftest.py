"""Shared fixtures; the measured figures are printed in the terminal summary."""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
IMAGES = sorted(DATA.glob("*.png"))

_FIGURES = []


@pytest.fixture
def figures():
    """``figures(line)`` records a measured figure for the terminal summary."""

    def add(line):
        print(line)
        _FIGURES.append(line)

    return add


def pytest_terminal_summary(terminalreporter):
    if _FIGURES:
        terminalreporter.section("voronoi_quality: measured figures")
        for line in _FIGURES:
            terminalreporter.write_line(line)


def pytest_report_header(config):
    import numpy

    import voronoi_quality

    return (
        f"voronoi_quality {voronoi_quality.__version__} from {os.path.dirname(voronoi_quality.__file__)}, "
        f"numpy {numpy.__version__}, cpus {os.cpu_count()}"
    )

import pytest

from .demorun import DemoRun


def pytest_configure(config):
    config.addinivalue_line("markers", "system: process-level tests of the whole system (each runs `eldercare demo` in real time, 40-70 s; make test runs them alone, after the rest)")


@pytest.fixture
def demo_factory(tmp_path):
    """Start ``eldercare demo`` with extra arguments; every demo started is stopped at the end."""
    runs: list[DemoRun] = []

    def start(*args: str, name: str = "run") -> DemoRun:
        run = DemoRun(tmp_path / name, *args)
        runs.append(run)
        return run

    yield start
    for run in runs:
        run.close()
        (run.run_dir / "console.txt").write_text(run.output + "\n")  # what the demo printed, for a failed test's post-mortem

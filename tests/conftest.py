"""Under bpy 4.2 (``python3 build.py test-bpy42``) the process leaves with pytest's own status
before Blender's teardown, which segfaults there (see ``ca2t_headless/bpy_module_exit.py``)."""
import sys


def pytest_sessionfinish(session, exitstatus):
    fix = sys.modules.get("ca2t_bpy_module_exit")
    if fix is not None:
        fix.set_status(int(exitstatus))


def pytest_report_header(config):
    """One line when the PartNet-Mobility fixture is missing: its tests then skip (``-rs`` in
    ``build.py test`` names each one and why in the summary)."""
    from shared_fixture import FIXTURE
    if not FIXTURE.is_dir():
        return (f"PartNet-Mobility fixture not found at {FIXTURE} (set CA2T_SHARED to the folder "
                "holding fixtures/): the tests that read it skip")
    return f"PartNet-Mobility fixture: {FIXTURE}"

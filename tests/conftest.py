"""Under bpy 4.2 (``python3 build.py test-bpy42``) the process leaves with pytest's own status
before Blender's teardown, which segfaults there (see ``ca2t_headless/bpy_module_exit.py``)."""
import sys


def pytest_sessionfinish(session, exitstatus):
    fix = sys.modules.get("ca2t_bpy_module_exit")
    if fix is not None:
        fix.set_status(int(exitstatus))

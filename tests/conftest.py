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


# ``python3 build.py test --fast`` runs ``-m "not slow and not blender_binary"``: these files are
# slow as a whole (they drive a Blender scene or binary, render, or train a network; together
# about 15 of the suite's 17 minutes on a loaded 2-core machine). A new test file that does any
# of that goes here; ``tests/test_fast_lane.py`` checks that every file importing bpy at its top
# is listed.
SLOW_FILES = {
    "test_addon.py", "test_addon_compact_prediction.py", "test_addon_dependency_status.py",
    "test_addon_hypotheses.py", "test_addon_install.py", "test_addon_install_stop.py",
    "test_addon_joint_background.py", "test_addon_joint_fix.py", "test_addon_mesh_cases.py",
    "test_addon_operator_safety.py", "test_addon_preferences.py", "test_addon_process_exit.py",
    "test_addon_scene_safety.py", "test_addon_ui.py", "test_batch.py", "test_critic.py",
    "test_demo_example.py", "test_evaluate.py", "test_extension_install.py", "test_extension_manifest.py",
    "test_extension_old_blender.py", "test_extension_unregister.py", "test_five_joints.py", "test_joints.py",
    "test_predictor.py", "test_render.py", "test_render_safety.py", "test_train.py", "test_transfer.py",
    "test_transfer_preview.py", "test_transfer_safety.py", "test_addon_edit_mode.py", "test_addon_gltf_scale.py",
    "test_addon_labels_and_reports.py", "test_addon_linked.py", "test_addon_render_modifiers.py",
    "test_addon_selected_parts.py", "test_addon_transfer_again.py", "test_user_blender.py",
    "test_addon_object_box.py",
    "test_addon_mask_preview.py",
}


def pytest_collection_modifyitems(config, items):
    import pytest
    for item in items:
        if item.path.name in SLOW_FILES:
            item.add_marker(pytest.mark.slow)

"""mutmut 2 hook: each mutated module runs only the fast tests that pin it, on a
numba cache from which the mutated module and every module that compiles it
in have been removed.

Why the cache matters: numba caches machine code per function and checks
only that function's own source file.  mech/body.py inlines the point laws of
mech/material.py (``inline="always"``), so after a mutation of material.py a
cached body_stress would still run the original law and the mutant would
survive unseen.  Each mutant therefore starts from a copy of a warm cache
(built by the baseline run from the unmutated tree) with the entries of the
mutated module and of its dependents deleted: those are compiled anew from
the mutated source, the rest is reused (recompiling body_stress costs 13 s).
Copied into the work tree by run.py and run there.
"""

import shutil
import sys
from pathlib import Path

#: module -> the tests that pin it, cheapest first (pytest stops at the first failure)
#: the pins of coupling/run/sdf1source.py (its own mutation run's survivors)
SOURCE_PINS = ("test_sdf1_coupling.py::test_the_source_names_its_fields_the_four_species_then_s",
               "test_sdf1_coupling.py::test_v_is_the_centroid_s_displacement_over_the_window_wherever_the_llp_starts",
               "test_sdf1_coupling.py::test_s_crosses_the_first_window_from_t_0",
               "test_sdf1_coupling.py::test_the_history_latest_signal_and_snapshots_are_those_of_their_own_times",
               "test_sdf1_coupling.py::test_with_sdf1_builds_the_case_s_stripe_solver_and_step_control")

TESTS = {
    "chem/model.py": ["test_chem_rhs.py", "test_chem_properties.py",
                      "test_chem_solver.py::test_pure_diffusion_conserves_mass_and_obeys_max_principle"],
    "chem/solver.py": ["test_chem_rhs.py", "test_chem_properties.py",
                       *(f"test_chem_solver.py::test_{name}" for name in (
                           "logistic_update_is_exact", "pure_diffusion_conserves_mass_and_obeys_max_principle",
                           "space_order_manufactured_steady_state", "time_order_is_one_on_the_wild_type",
                           "species_stay_in_unit_interval_from_random_states",
                           "default_fipy_tolerance_freezes_slow_dynamics_and_ours_does_not"))],
    "chem/stepping.py": ["test_chem_stepping.py", "test_chem_solver.py::test_species_stay_in_unit_interval_from_random_states"],
    "chem/fvmesh.py": ["test_chem_rhs.py", "test_chem_properties.py"],
    "mech/material.py": ["test_mech_material.py", "test_mech_closed_form.py", "test_mech_properties.py",
                         "test_mech_body.py::test_fused_loop_equals_the_laws_one_by_one",
                         "test_mech_body.py::test_inverted_triangles_are_counted",
                         "test_mech_adhesion.py::test_output_stress_of_a_rotated_homogeneous_stretch"],
    "mech/body.py": ["test_mech_closed_form.py", "test_mech_properties.py", "test_mech_body.py",
                     "test_mech_quasistatic.py"],
    "mech/fem.py": ["test_mech_fem.py", "test_mech_adhesion.py", "test_mech_quasistatic.py"],
    "coupling/llp/activation.py": ["test_activation.py",
                                   "test_sdf1_coupling.py::test_led_by_narrows_the_coordinated_cells_and_moves_the_wave_"
                                   "origin"],
    "coupling/llp/polarity.py": ["test_polarity.py"],
    "coupling/llp/geometry.py": ["test_geometry.py", "test_mech_adhesion.py", "test_mesh.py"],
    # what decides the numbers a user reads and the runs reused (issue 23)
    "coupling/llp/c4reading.py": ["test_coupled_loop.py::test_c4_readings_by_hand",
                              "test_coupled_loop.py::test_c4_readings_scale_the_strain"],
    "coupling/llp/transfer.py": [f"test_transfer.py::test_{name}" for name in (
        "two_unit_squares_by_hand", "cell_mean_matrix_by_hand_and_missing_cells", "triangle_areas",
        "triangle_areas_away_from_the_origin", "cell_means_of_cells_smaller_than_a_unit_area",
        "triangles_that_only_touch_take_no_entry",
        "a_target_triangle_outside_the_source_takes_its_nearest_source_triangle",
        "constants_are_kept_and_integrals_up_to_the_boundary_mismatch",
        "cell_means_are_area_means_and_agree_across_meshes", "transfer_error_falls_at_first_order_in_the_source_size")],
    "coupling/run/coupled.py": ["test_coupled_pins.py", "test_coupled_loop.py",
                                "test_sdf1_coupling.py::test_the_sdf1_readings_put_s_in_eq31_or_choose_the_leaders"],
    # SDF-1, the fifth species (issue 26)
    "chem/sdf1.py": ["test_sdf1.py"],
    "coupling/llp/stripe.py": ["test_stripe.py", "test_sdf1_coupling.py::test_s_sees_the_velocity_of_the_last_window_the_mechanics_"
                               "crossed_and_the_receptors_at_the_next_time", "test_sdf1_coupling.py::test_a_resumed_"
                               "source_gives_the_same_numbers_as_one_that_ran_through"],
    "coupling/llp/sdf1reading.py": ["test_sdf1_coupling.py::test_a_reading_cannot_change_once_registered",
                                    "test_sdf1_coupling.py::test_the_lead_row_is_the_row_of_highest_mean_signal_and_"
                                    "the_bow_most_of_equals",
                                    "test_sdf1_coupling.py::test_the_sdf1_readings_put_s_in_eq31_or_choose_the_leaders"],
    "coupling/run/sdf1source.py": [*SOURCE_PINS, "test_sdf1_coupling.py::test_s_sees_the_velocity_of_the_last_window_the_mechanics_"
                                   "crossed_and_the_receptors_at_the_next_time", "test_sdf1_coupling.py::test_a_resumed_"
                                   "source_gives_the_same_numbers_as_one_that_ran_through"],
    "coupling/cases/sdf1case.py": ["test_sdf1_case.py"],
    "coupling/run/sdf1gradient.py": ["test_sdf1_gradient.py"],
    "coupling/studies/sdf1_report.py": ["test_sdf1_report.py"],
    "coupling/studies/conclusions.py": ["test_conclusions_pins.py", *(f"test_robustness.py::test_{name}" for name in (
        "the_papers_own_numbers_pass_every_conclusion", "each_conclusion_fails_when_its_own_numbers_break",
        "a_verdict_inside_the_seed_spread_says_so", "a_verdict_that_turns_with_the_screenings_own_error_is_marked"))],
    "coupling/run/steptrackers.py": ["test_steptrackers_pins.py"],
    "coupling/run/output.py": ["test_output_pins.py"],
    "coupling/studies/sweep.py": ["test_sweep_pins.py"],
    "coupling/studies/report.py": ["test_report_pins.py"],
    "coupling/run/checkpoint.py": ["test_checkpoint_pins.py"],
    # the base modules of issue 24: the run folders' file helpers, the one reader of the limits
    "coupling/files.py": ["test_files_pins.py", "test_output_pins.py"],
    # the stoppable pool of llp report (issue 36), its processes faked
    "coupling/studies/pool.py": ["test_pool_pins.py"],
    "coupling/limits.py": ["test_limits_pins.py", "test_faults.py::test_the_step_limit_is_a_setting",
                           "test_mesh_faults.py::test_the_limit_is_a_setting_and_case_files_meet_it_too",
                           "test_faults.py::test_a_run_too_long_for_its_series_is_refused_up_front",
                           "test_mesh_faults.py::test_an_enormous_mesh_is_refused_in_one_line_"
                           "before_anything_is_written"],
    # the calibration (issue 36): the statistics, the calibration file and study, their page
    "coupling/stats/design.py": ["test_stats_pins.py"],
    "coupling/stats/emulator.py": ["test_stats_pins.py"],
    "coupling/stats/history.py": ["test_stats_pins.py"],
    "coupling/stats/sensitivity.py": ["test_stats_pins.py"],
    "coupling/cases/calibration.py": ["test_calibration_file_pins.py", "test_calibration_file.py"],
    "coupling/studies/calibrate.py": ["test_calibrate_pins.py"],
    "coupling/studies/calibration_doc.py": ["test_calibration_doc_pins.py"],
    "coupling/api.py": ["test_api_pins.py"],
}

#: modules whose compiled functions inline another module's (mutating the key invalidates these too)
COMPILED_INTO = {"mech/material.py": ["mech/body.py"]}

WARM = Path(".numba-warm")       # relative to the work tree, where mutmut runs
FRESH = Path(".numba-mutant")
#: the work tree's own ``llpmodel`` namespace (links to its chem/, mech/, coupling/, cases/, made by
#: run.py), first on the tests' PYTHONPATH: the editable install maps ``llpmodel`` to the checkout,
#: whose unmutated modules the tests would otherwise import, so that every mutant survived
PACKAGE = Path(".llpmodel")


def package_path(tree: Path) -> str:
    """The PYTHONPATH under which ``tree``'s tests import ``tree``'s modules."""
    return str((tree / PACKAGE).resolve())


def command(tests: list[str], cache: Path, tree: Path) -> str:
    """The test command in work tree ``tree``; any failure exits 1, the only code mutmut 2 counts
    as a kill (pytest exits 2 when a mutant breaks the import of a test module).  A mutant that
    keeps the tests running past 3 minutes (they take under one) has broken them too: a stalled
    step loop would otherwise hold the run for mutmut's own limit, ten baselines."""
    paths = " ".join(f"tests/{t}" for t in tests)
    return (f"sh -c \"env PYTHONPATH={package_path(tree)} NUMBA_CACHE_DIR={cache.resolve()} timeout 180 "
            f"{sys.executable} -m pytest -x -q -p no:cacheprovider -n 0 -m 'not slow' {paths} || exit 1\"")


def fresh_cache(mutated: str) -> Path:
    """A copy of the warm cache without the entries of ``mutated`` and of the modules it is compiled into."""
    shutil.rmtree(FRESH, ignore_errors=True)
    if WARM.exists():
        shutil.copytree(WARM, FRESH)
    FRESH.mkdir(exist_ok=True)
    for rel in [mutated, *COMPILED_INTO.get(mutated, [])]:
        stem = Path(rel).stem
        for entry in FRESH.rglob(f"{stem}.*"):
            if entry.suffix in (".nbi", ".nbc") and entry.parent.name.startswith(Path(rel).parent.name + "_"):
                entry.unlink()
    return FRESH


def pre_mutation(context) -> None:
    rel = Path(context.filename).as_posix()
    context.config.test_command = command(TESTS[rel], fresh_cache(rel), Path.cwd())

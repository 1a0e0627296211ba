# Regression tests of issue 12 (hardening): the time plan, the blow-up guard, sizes, signals,
# write failures and messages. Each deck in inputs/hard_*.prm is tiny_box.prm or pd_tiny.prm
# with the one defect its first line names; before the fix each hung, crashed or "completed".

# --- The time plan ---------------------------------------------------------------------------
shard_regression(end_time_zero INPUT ${IN}/hard_end_time_zero.prm EXIT 2
                 REGEX "key 'Time/end time': expected a positive, finite end time, got 0 s"
                 OPTIONS -DEXPECT_ABSENT=out)
shard_regression(pd_end_time_zero INPUT ${IN}/hard_pd_end_time_zero.prm EXIT 2
                 REGEX "key 'Time/end time': expected a positive, finite end time" OPTIONS -DEXPECT_ABSENT=out)
shard_regression(tiny_fixed_step INPUT ${IN}/hard_tiny_step.prm EXIT 2
                 REGEX "key 'Time/end time': the run needs 5e\\+294 steps .*more than 1e\\+09")
shard_regression(huge_end_time INPUT ${IN}/hard_huge_end_time.prm EXIT 2
                 REGEX "key 'Time/end time': the run needs [0-9.]+e\\+31[0-9] steps|the run needs inf steps")
shard_regression(huge_end_time_max_steps INPUT ${IN}/hard_huge_end_time_max_steps.prm EXIT 0
                 REGEX "used [0-9.e-]+ s \\(safety 0\\.5[0-9]*\\), 5 steps to t = ")
shard_regression(many_steps_warning COMMAND check INPUT ${IN}/hard_many_steps.prm EXIT 0
                 REGEX "warning +the run needs [0-9.]+e\\+07 steps")
# --- Constants whose stable step is 0 or huge --------------------------------------------------
shard_regression(density_huge INPUT ${IN}/hard_density_huge.prm EXIT 2
                 REGEX "key 'Material 1': the longitudinal wave speed .* is [0-9.e+-]+ m/s, outside \\[1, 1e5\\]")
shard_regression(modulus_huge INPUT ${IN}/hard_modulus_huge.prm EXIT 2
                 REGEX "key 'Material 1': the longitudinal wave speed .* outside \\[1, 1e5\\]")
# --- Non-finite initial state: refused before anything is written ------------------------------
shard_regression(initial_velocity_huge INPUT ${IN}/hard_initial_velocity_huge.prm EXIT 2
                 REGEX "non-finite initial state .*kinetic energy inf J" OPTIONS -DEXPECT_ABSENT=out)
shard_regression(initial_velocity_nan INPUT ${IN}/hard_initial_velocity_nan.prm EXIT 2
                 REGEX "non-finite initial state" OPTIONS -DEXPECT_ABSENT=out)
# Energies that overflow while u and v stay finite are a blow-up (inf > 10 inf was false).
shard_regression(energy_overflow INPUT ${IN}/hard_velocity_overflow.prm EXIT 3
                 REGEX "numerical blow-up: non-finite (energy|displacement or velocity) at step 1,"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out -DEXPECT_JSON=out/run.json -DEXPECT_STATUS=blow-up)
# A NaN boundary velocity shows at t = 0 already (the end-of-step velocities of the initial state).
shard_regression(boundary_velocity_nan INPUT ${IN}/hard_boundary_velocity_nan.prm EXIT 2
                 REGEX "non-finite initial state" OPTIONS -DEXPECT_ABSENT=out)
# --- Peridynamic set-up --------------------------------------------------------------------------
shard_regression(pd_horizon_not_above_dx INPUT ${IN}/hard_pd_horizon_dx.prm EXIT 2
                 REGEX "the horizon 0\\.001 m does not exceed the lattice spacing 0\\.001 m")
shard_regression(rigid_body_inside INPUT ${IN}/hard_rigid_inside.prm EXIT 2
                 REGEX "rigid body 'ball' starts inside the particles")
# --- Sizes: refused in seconds with the estimate and the key ------------------------------------
shard_regression(pd_tiny_spacing INPUT ${IN}/hard_pd_tiny_spacing.prm EXIT 2
                 REGEX "key 'Peridynamics/lattice spacing': the problem needs about [0-9.e+]+ GB per rank \\(1\\.5[0-9]e\\+11 particles")
# Every particle bonded to every other, and a stable step of 1.8e308 s: refused.
shard_regression(pd_huge_horizon COMMAND check INPUT ${IN}/hard_pd_horizon_huge.prm EXIT 2
                 REGEX "the horizon 1e\\+308 m exceeds the size of the bodies")
shard_regression(fe_too_many_cells COMMAND check INPUT ${IN}/hard_fe_refinements.prm EXIT 2
                 REGEX "key 'Mesh/global refinements': the problem needs about .*2\\.75e\\+11 cells")
shard_regression(check_reports_memory COMMAND check INPUT ${IN}/pd_tiny.prm EXIT 0
                 REGEX "memory +estimate [0-9.]+ GB per rank of [0-9.]+ GB available \\([0-9.]+ particles")
# --- Messages ----------------------------------------------------------------------------------
foreach(command run check material particles print-parameters)
  shard_regression(help_${command} COMMAND "${command} --help" EXIT 0 REGEX "usage: shard ${command}")
endforeach()

# --- Cases with more than one command: tests/regression/scripts/hardening.sh -----------------
string(JOIN " " mpi_command ${SHARD_MPIEXEC} ${SHARD_MPIEXEC_FLAGS})
foreach(case sigterm sigint sigterm_mpi file_size_limit rerun_same_folder tab_in_name particles_truncated)
  add_test(NAME regression.hardening_${case}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/hardening.sh $<TARGET_FILE:shard> ${CMAKE_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/hardening_${case} ${case}
                   "${mpi_command}")
  set_tests_properties(regression.hardening_${case} PROPERTIES LABELS regression TIMEOUT 120)
endforeach()
set_tests_properties(regression.hardening_sigterm_mpi PROPERTIES PROCESSORS 2)

# --- shard material ------------------------------------------------------------------------------
shard_regression(material_table_det INPUT ${IN}/hard_material_table_det.prm COMMAND material EXIT 2
                 REGEX "hard_material_table_det\\.csv: key 'Path/table file': data row 3 \\(time 2e-06 s\\): .*det F = -0\\.5"
                 OPTIONS -DEXPECT_ABSENT=out/material.csv)
shard_regression(material_increments INPUT ${IN}/hard_material_increments.prm COMMAND material EXIT 2
                 REGEX "key 'Path/increments': expected at most 10000000 increments, got 2000000000")
shard_regression(material_subnormal INPUT ${IN}/hard_material_subnormal.prm COMMAND material EXIT 2
                 REGEX "key 'Material point/parameters/D1': '1e-320' is outside the range of a normal double")
shard_regression(material_include_self INPUT ${IN}/hard_material_include_self.prm COMMAND material EXIT 2
                 REGEX "hard_material_include_self\\.prm.*makes a cycle")
shard_regression(material_duplicate_key INPUT ${IN}/hard_material_duplicate.prm COMMAND material EXIT 2
                 REGEX "key 'Material point/parameter set': set twice, at line 4 and at line 5")

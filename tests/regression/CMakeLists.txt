# Regression tests: the shard command end to end (exit codes, messages, output files), each
# through run_shard.cmake in its own work directory build/tests/regression/<name>.
set(IN ${CMAKE_CURRENT_SOURCE_DIR}/inputs)

# shard_regression(name EXIT code [REGEX re] [COMMAND "args"] [INPUT file] [OPTIONS -Dk=v ...])
function(shard_regression name)
  cmake_parse_arguments(T "" "EXIT;REGEX;COMMAND;INPUT" "OPTIONS" ${ARGN})
  set(defs -DSHARD=$<TARGET_FILE:shard> -DWORKDIR=${CMAKE_CURRENT_BINARY_DIR}/${name}
           -DEXPECT_EXIT=${T_EXIT})
  foreach(key REGEX COMMAND INPUT)
    if(DEFINED T_${key})
      set(var ${key})
      if(key STREQUAL "REGEX")
        set(var EXPECT_REGEX)
      endif()
      list(APPEND defs "-D${var}=${T_${key}}")
    endif()
  endforeach()
  add_test(NAME regression.${name}
           COMMAND ${CMAKE_COMMAND} ${defs} ${T_OPTIONS} -P ${CMAKE_CURRENT_SOURCE_DIR}/run_shard.cmake)
  set_tests_properties(regression.${name} PROPERTIES LABELS regression)
endfunction()

# --- Valid runs --------------------------------------------------------------------------------
# A tiny .prm run completes and leaves a clean output folder.
shard_regression(run_prm INPUT ${IN}/tiny_box.prm EXIT 0 REGEX "output +out/solution\\.pvd"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out)
# The same problem as JSON runs too.
shard_regression(run_json INPUT ${IN}/tiny_box.json EXIT 0 REGEX "output +out/solution\\.pvd"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out)
# A 2D input may rely on the defaults (initial velocity, components, value, lower corner).
shard_regression(defaults_2d COMMAND check INPUT ${IN}/defaults_2d.prm EXIT 0 REGEX "mesh +4 cells, 2D")
# An infinite traction at t > 3e-7 is a blow-up (exit 3); the rows before it stay, finite.
shard_regression(blow_up INPUT ${IN}/blow_up.prm EXIT 3 REGEX "blow-up"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out)

# --- Bad input: exit 2 and a message naming the file and the key or what was expected ---------
# The input file does not exist.
shard_regression(missing_input INPUT ${IN}/does_not_exist.prm EXIT 2
                 REGEX "does_not_exist\\.prm: the input file does not exist")
# The input path is a directory.
shard_regression(input_is_directory INPUT input_dir.prm EXIT 2 OPTIONS -DMAKE_DIR=input_dir.prm
                 REGEX "input_dir\\.prm: the input path is not a regular file")
# The input file ends in neither .prm nor .json.
shard_regression(wrong_extension INPUT ${IN}/wrong_extension.txt EXIT 2
                 REGEX "wrong_extension\\.txt: expected an input file ending in \\.prm or \\.json")
# A key that is not declared.
shard_regression(unknown_key INPUT ${IN}/unknown_key.prm EXIT 2
                 REGEX "unknown_key\\.prm: .*No entry with name <densty>")
# A subsection that is not declared.
shard_regression(unknown_subsection INPUT ${IN}/unknown_subsection.prm EXIT 2
                 REGEX "unknown_subsection\\.prm: .*no such subsection.*Outptu")
# Text where a number is expected.
shard_regression(wrong_type INPUT ${IN}/wrong_type.prm EXIT 2
                 REGEX "wrong_type\\.prm: .*soon for the entry named end time .*Double")
# A negative density.
shard_regression(negative_density INPUT ${IN}/negative_density.prm EXIT 2
                 REGEX "negative_density\\.prm: key 'Material 1/density': expected a positive number")
# A negative Young's modulus.
shard_regression(negative_youngs_modulus INPUT ${IN}/negative_youngs_modulus.prm EXIT 2
                 REGEX "youngs_modulus\\.prm: key 'Material 1/Young's modulus': expected a positive number")
# Poisson ratio 0.5 (the upper bound is excluded).
shard_regression(poisson_half INPUT ${IN}/poisson_half.prm EXIT 2
                 REGEX "poisson_half\\.prm: key 'Material 1/Poisson ratio': expected a value in \\(-1, 0\\.5\\)")
# Poisson ratio -1 (the lower bound is excluded).
shard_regression(poisson_minus_one INPUT ${IN}/poisson_minus_one.prm EXIT 2
                 REGEX "poisson_minus_one\\.prm: key 'Material 1/Poisson ratio': expected a value in \\(-1, 0\\.5\\)")
# A Material subsection for an id the mesh does not have.
shard_regression(material_not_in_mesh INPUT ${IN}/material_not_in_mesh.prm EXIT 2
                 REGEX "material_not_in_mesh\\.prm: key 'Material 7': .*has no material id 7")
# A Boundary subsection for an id the mesh does not have.
shard_regression(boundary_not_in_mesh INPUT ${IN}/boundary_not_in_mesh.prm EXIT 2
                 REGEX "boundary_not_in_mesh\\.prm: key 'Boundary 9': .*has no boundary id 9")
# Mesh cells of a material id without a Material subsection.
shard_regression(material_without_section INPUT ${IN}/material_without_section.prm EXIT 2
                 REGEX "material_without_section\\.prm: key 'Material 1': .*no subsection 'Material 1'")
# A gmsh file that does not exist.
shard_regression(missing_gmsh_file INPUT ${IN}/missing_gmsh_file.prm EXIT 2
                 REGEX "missing_gmsh_file\\.prm: key 'Mesh/file': cannot open mesh file '[^']*no_such_mesh\\.msh'")
# An output folder that cannot be created (its parent is a regular file).
shard_regression(unwritable_folder INPUT ${IN}/unwritable_folder.prm EXIT 2 OPTIONS -DMAKE_FILE=blocker
                 REGEX "unwritable_folder\\.prm: key 'Output/folder': cannot create the output folder 'blocker/sub'")
# A boundary value that muParser cannot parse.
shard_regression(bad_expression INPUT ${IN}/bad_expression.prm EXIT 2
                 REGEX "bad_expression\\.prm: key 'Boundary 0/value': cannot parse")
# A JSON input that is not valid JSON.
shard_regression(json_invalid INPUT ${IN}/invalid.json EXIT 2 REGEX "invalid\\.json: not valid JSON")
# A JSON input with dimension 4.
shard_regression(json_out_of_range INPUT ${IN}/out_of_range.json EXIT 2
                 REGEX "out_of_range\\.json: .*value 4 for the entry named dimension.*Integer range 2\\.\\.\\.3")

# --- Commands ----------------------------------------------------------------------------------
# shard check on the shipped example reports the stable time step.
shard_regression(check_wave_bar COMMAND check INPUT ${CMAKE_SOURCE_DIR}/examples/wave_bar/wave_bar.prm
                 EXIT 0 REGEX "time step +stable [0-9]")
# shard --version.
shard_regression(version COMMAND --version EXIT 0 REGEX "shard [0-9]")
# The markdown reference lists the repeated subsections.
shard_regression(print_parameters_markdown COMMAND "print-parameters --format markdown" EXIT 0
                 REGEX "Material <id>")
# An unknown command is bad input.
shard_regression(unknown_command COMMAND frobnicate EXIT 2 REGEX "unknown command 'frobnicate'")
# --- shard study: bad study files are exit 2 before any run, naming the key -----------------------
shard_regression(study_unknown_key COMMAND study INPUT ${IN}/study_unknown_key.prm EXIT 2
                 REGEX "study_unknown_key\\.prm.*Parameter density/key.*has no key 'Material 1/densty'")
shard_regression(study_bad_value COMMAND study INPUT ${IN}/study_bad_value.prm EXIT 2
                 REGEX "Parameter density/values.*run_002 \\(density = -1\\) is not a valid input")
shard_regression(study_unknown_metric COMMAND study INPUT ${IN}/study_unknown_metric.prm EXIT 2
                 REGEX "Study/metrics.*no figure 'crack_speed'.*known: step, time")
shard_regression(study_missing_base COMMAND study INPUT ${IN}/study_missing_base.prm EXIT 2
                 REGEX "Study/base input.*no_such_input\\.prm: the input file does not exist")
shard_regression(study_no_parameter COMMAND study INPUT ${IN}/study_no_parameter.prm EXIT 2
                 REGEX "at least one 'subsection Parameter <name>'")
shard_regression(study_zip_lengths COMMAND study INPUT ${IN}/study_zip_lengths.prm EXIT 2
                 REGEX "Parameter end/values.*combine = zip needs lists of one length")
shard_regression(study_zip_same_run COMMAND study INPUT ${IN}/study_zip_same_run.prm EXIT 2
                 REGEX "Parameter density/values.*combine = zip: runs 1 and 2 have the same values")
shard_regression(study_zip_repeats COMMAND "study --dry-run" INPUT ${IN}/study_zip_repeats.prm EXIT 0
                 REGEX "2 runs of .*tiny_box\\.prm.*dry run     the decks are written and valid")
shard_regression(study_unknown_study_key COMMAND study INPUT ${IN}/study_unknown_study_key.prm EXIT 2
                 REGEX "Line <5> of file <.*study_unknown_study_key\\.prm>: No entry with name <metric>")
shard_regression(study_duplicate_value COMMAND study INPUT ${IN}/study_duplicate_value.prm EXIT 2
                 REGEX "Parameter density/values.*the value '7850' is given twice")
shard_regression(study_launcher_missing COMMAND study INPUT ${IN}/study_launcher_missing.prm EXIT 2
                 REGEX "Study/launcher.*'no_such_launcher' is not an executable found on PATH")
shard_regression(study_folder_file COMMAND study INPUT ${IN}/study_folder_file.prm EXIT 2
                 REGEX "Study/folder.*notafolder' exists and is not a folder" OPTIONS -DMAKE_FILE=notafolder)
shard_regression(study_bad_jobs COMMAND "study --jobs 0" INPUT ${IN}/study_unknown_key.prm EXIT 2
                 REGEX "--jobs.*expected a whole number")
# docs/study.md is the current output of print-parameters --study --format markdown.
shard_regression(docs_study_md COMMAND "print-parameters --study --format markdown" EXIT 0
                 OPTIONS -DEXPECT_STDOUT_FILE=${CMAKE_SOURCE_DIR}/docs/study.md
                 "-DSTALE_MESSAGE=docs/study.md is stale: regenerate with build/shard print-parameters --study --format markdown > docs/study.md")

# docs/input.md is the current output of print-parameters --format markdown.
shard_regression(docs_input_md COMMAND "print-parameters --format markdown" EXIT 0
                 OPTIONS -DEXPECT_STDOUT_FILE=${CMAKE_SOURCE_DIR}/docs/input.md
                 "-DSTALE_MESSAGE=docs/input.md is stale: regenerate with build/shard print-parameters --format markdown > docs/input.md")

# --- Gmsh meshes (meshes/README.md), drawn in mm, read with length scale 0.001 -----------------
# bar_3d: 0.1 x 0.005 x 0.005 m = 2.5e-6 m^3 of steel at 7850 kg/m^3 -> 0.019625 kg.
shard_regression(gmsh_bar_3d COMMAND check INPUT ${IN}/gmsh_bar_3d.prm EXIT 0
                 REGEX "mesh +160 cells, 3D.*mass +0\\.01962[45]")
shard_regression(gmsh_bar_3d_v2 COMMAND check INPUT ${IN}/gmsh_bar_3d_v2.prm EXIT 0
                 REGEX "mesh +160 cells, 3D.*mass +0\\.01962[45]")
# plate_2d (per metre of thickness): 0.025 x 0.02 m = 5e-4 m^2 per half; steel 7850 x 5e-4 =
# 3.925 kg plus aluminium 2700 x 5e-4 = 1.35 kg -> 5.275 kg.
shard_regression(gmsh_plate_2d COMMAND check INPUT ${IN}/gmsh_plate_2d.prm EXIT 0
                 REGEX "mesh +160 cells, 2D.*mass +5\\.27[45]")
shard_regression(gmsh_plate_2d_v2 COMMAND check INPUT ${IN}/gmsh_plate_2d_v2.prm EXIT 0
                 REGEX "mesh +160 cells, 2D.*mass +5\\.27[45]")

# --- Generators and local refinement (cell counts and masses derived in each input's header) ---
shard_regression(generator_plate_3d COMMAND check INPUT ${IN}/generator_plate_3d.prm EXIT 0
                 REGEX "mesh +400 cells, 3D.*mass +0\\.3925 kg")
shard_regression(generator_cylinder COMMAND check INPUT ${IN}/generator_cylinder.prm EXIT 0
                 REGEX "mesh +3200 cells, 3D.*mass +0\\.12016[0-9]* kg")
shard_regression(refine_material COMMAND check INPUT ${IN}/refine_material.prm EXIT 0
                 REGEX "mesh +400 cells, 2D.*mass +5\\.275 kg")
shard_regression(refine_material_too_many COMMAND check INPUT ${IN}/refine_material_too_many.prm EXIT 2
                 REGEX "Mesh/local refinements'?: 12 rounds of 80 selected cells would make up to 1\\.34e\\+09 cells")
# A probe outside the mesh is an input error.
shard_regression(probe_outside COMMAND check INPUT ${IN}/probe_outside.prm EXIT 2
                 REGEX "Probe far/location.*outside the mesh")

# --- shard material (the single-point driver) ---------------------------------------------------
shard_regression(material_example COMMAND material INPUT ${CMAKE_SOURCE_DIR}/examples/material_point/aln_uniaxial_strain.prm
                 EXIT 0 REGEX "4000 increments of path uniaxial-strain.*material\\.csv")
shard_regression(material_sic_warns COMMAND material INPUT ${IN}/material_sic.prm EXIT 0
                 REGEX "warning: .*inconsistent")
shard_regression(material_unknown_model COMMAND material INPUT ${IN}/material_unknown_model.prm EXIT 2
                 REGEX "material_unknown_model\\.prm.*marble.*elastic.*jh2")
shard_regression(material_unknown_key COMMAND material INPUT ${IN}/material_unknown_key.prm EXIT 2
                 REGEX "key 'Material point/parameters': jh2: unknown parameter 'FS'")
shard_regression(material_bad_beta COMMAND material INPUT ${IN}/material_bad_beta.prm EXIT 2
                 REGEX "BETA")
shard_regression(material_rotated_shear COMMAND material INPUT ${IN}/material_rotated_shear.prm EXIT 0
                 REGEX "500 increments of path simple-shear")
# docs/material_input.md is the current output of print-parameters --material --format markdown.
shard_regression(docs_material_input_md COMMAND "print-parameters --material --format markdown" EXIT 0
                 OPTIONS -DEXPECT_STDOUT_FILE=${CMAKE_SOURCE_DIR}/docs/material_input.md
                 "-DSTALE_MESSAGE=docs/material_input.md is stale: regenerate with build/shard print-parameters --material --format markdown > docs/material_input.md")

# --- Peridynamic runs (Problem/model = pd) ---------------------------------------------------
# A tiny PD impact completes: particles in solution.pvd (multiblock), bodies.csv.
shard_regression(pd_run INPUT ${IN}/pd_tiny.prm EXIT 0 REGEX "particles +[0-9]+ in 2 bodies.*bodies\\.csv"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out)
shard_regression(pd_both_horizons INPUT ${IN}/pd_both_horizons.prm EXIT 2
                 REGEX "Peridynamics/horizon'?: give either 'horizon' or 'horizon factor'")
shard_regression(pd_overlap INPUT ${IN}/pd_overlap.prm EXIT 2 REGEX "Body ball'?: overlaps body 'block' at the start")
shard_regression(pd_unknown_set INPUT ${IN}/pd_unknown_set.prm EXIT 2 REGEX "Material 1/parameter set.*unobtainium")
shard_regression(pd_empty_body INPUT ${IN}/pd_empty_body.prm EXIT 2 REGEX "Body ball/shape'?: no lattice point")
shard_regression(pd_missing_material INPUT ${IN}/pd_missing_material.prm EXIT 2
                 REGEX "Body block/material id'?: no 'Material 7' subsection")
shard_regression(pd_time_step INPUT ${IN}/pd_time_step.prm EXIT 2 REGEX "Time/time step'?: the fixed time step")
shard_regression(fe_with_jh2 INPUT ${IN}/fe_with_jh2.prm EXIT 2 REGEX "Material 1/model'?: the FE far field is linear elastic")
# shard particles on a missing snapshot: exit 2 naming the file.
shard_regression(particles_missing COMMAND "particles missing.vtp" EXIT 2 REGEX "missing\\.vtp.*no such file")
# A body filled from the cells of a gmsh mesh: 100 x 5 x 5 particles, volumes summing to the mesh's
# (mass 7850 x 2.5e-6 kg of the bar + the ball's 7850 x 4/3 pi 1.5e-3^3 = 0.019736 kg).
shard_regression(pd_mesh_body INPUT ${IN}/pd_mesh_body.prm EXIT 0 REGEX "particles +2519 in 2 bodies.*mass +0\\.019736 kg"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out)
# The same in 2D (plate_2d.msh, 50 x 20 mm, both materials): 1000 particles, 7.85 kg per metre of
# thickness; the body gives no corners (issue 13).
shard_regression(pd_mesh_body_2d INPUT ${IN}/pd_mesh_body_2d.prm EXIT 0 REGEX "particles +1000 in 1 bod.*mass +7\\.85 kg"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out)
# Pre-cracks (issue 13): the bonds cut against direct counts (see the inputs), and their errors.
shard_regression(pd_pre_crack_2d INPUT ${IN}/pd_pre_crack_2d.prm EXIT 0 REGEX "pre-cracks +1, 352 bonds cut"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out)
shard_regression(pd_pre_crack_3d INPUT ${IN}/pd_pre_crack_3d.prm EXIT 0 REGEX "pre-cracks +1, 2608 bonds cut"
                 OPTIONS -DCHECK_OUTPUT_FOLDER=out)
shard_regression(pd_weibull_modulus_small INPUT ${IN}/pd_weibull_modulus_small.prm EXIT 2
                 REGEX "key 'Material 1/Peridynamics/Weibull modulus': expected 0 \\(uniform strength\\) or at least 1")
shard_regression(pd_pre_crack_misses INPUT ${IN}/pd_pre_crack_misses.prm EXIT 2
                 REGEX "key 'Pre-crack notch/points': the pre-crack cuts no bond")
shard_regression(pd_pre_crack_3d_points INPUT ${IN}/pd_pre_crack_3d_points.prm EXIT 2
                 REGEX "key 'Pre-crack notch/points': point 1 has 3 coordinates, expected 2")
# In a coupled run: accepted inside the core (the count from the run's positions, see the deck),
# refused where it reaches the blended layer.
shard_regression(coupled_pre_crack_2d INPUT ${IN}/coupled_pre_crack_2d.prm EXIT 0
                 REGEX "pre-cracks +1, 132 bonds cut" OPTIONS -DCHECK_OUTPUT_FOLDER=out)
shard_regression(coupled_pre_crack_layer INPUT ${IN}/coupled_pre_crack_layer.prm EXIT 2
                 REGEX "key 'Pre-crack notch/points': the pre-crack reaches the blended layer")
shard_regression(plane_stress_3d INPUT ${IN}/plane_stress_3d.prm EXIT 2
                 REGEX "key 'Problem/2D model': plane stress needs dimension = 2")
# A particle set of type initial-velocity (x only): a rigid translation of 0.018 J, no strain.
shard_regression(pd_initial_velocity_set INPUT ${IN}/pd_initial_velocity_set.prm EXIT 0
                 REGEX "energy +kinetic 0\\.018 J, strain 0 J" OPTIONS -DCHECK_OUTPUT_FOLDER=out)
# The coupled model (issue 5): a run (particle count and mass from the geometry, see the input)
# and its input errors.
shard_regression(coupled_bar INPUT ${IN}/coupled_bar.prm EXIT 0
                 REGEX "particles +1920 \\(1664 tied.*mass +0\\.007536 kg" OPTIONS -DCHECK_OUTPUT_FOLDER=out)
shard_regression(coupled_bar_2d INPUT ${IN}/coupled_bar_2d.prm EXIT 0
                 REGEX "particles +240 \\(208 tied.*mass +1\\.884 kg" OPTIONS -DCHECK_OUTPUT_FOLDER=out)
shard_regression(coupled_repartition INPUT ${IN}/coupled_repartition.prm EXIT 2
                 REGEX "Peridynamics/repartition distance'?: migration is for 'Problem/model = pd'")
shard_regression(coupled_core_everywhere INPUT ${IN}/coupled_core_everywhere.prm EXIT 2
                 REGEX "Coupling'?: the core and its layer leave no cell to the elements")
shard_regression(coupled_adaptivity_pmb INPUT ${IN}/coupled_adaptivity_pmb.prm EXIT 2
                 REGEX "Material 2/Peridynamics/model'?: Coupling/adaptivity can put any mesh cell into the layer")
shard_regression(coupled_adaptivity_margin INPUT ${IN}/coupled_adaptivity_margin.prm EXIT 2
                 REGEX "Coupling/adaptivity margin'?: expected auto or a length of at least 0 m, got -1e-3")
shard_regression(coupled_adaptivity_no_criterion INPUT ${IN}/coupled_adaptivity_no_criterion.prm EXIT 2
                 REGEX "Coupling/adaptivity'?: adaptivity = true with every criterion off")
# Refinement ahead of the core (issue 15): bad keys, and a coarse cell with a loaded face in the region.
shard_regression(coupled_adaptivity_rebalance INPUT ${IN}/coupled_adaptivity_rebalance.prm EXIT 2
                 REGEX "Coupling/adaptivity rebalance'?: expected 0 \\(never\\) or a work spread of at least 1.*got 0\\.5")
shard_regression(coupled_adaptivity_cell_size INPUT ${IN}/coupled_adaptivity_cell_size.prm EXIT 2
                 REGEX "Coupling/adaptivity cell size'?: expected auto or a length above 0 m, got 0")
shard_regression(coupled_adaptivity_loaded_coarse INPUT ${IN}/coupled_adaptivity_loaded_coarse.prm EXIT 2
                 REGEX "Mesh'?: cells of 0\\.004 m in the blended region are coarser than the layer.*refines no cell with a loaded face")
shard_regression(coupled_rebalance INPUT ${IN}/coupled_rebalance.prm EXIT 2
                 REGEX "Peridynamics/rebalance imbalance'?: rebalancing is for 'Problem/model = pd'")
# Rebalancing (issue 14): a threshold at or below 1, and no steps between the checks.
shard_regression(pd_rebalance_below_one INPUT ${IN}/pd_rebalance_below_one.prm EXIT 2
                 REGEX "pd_rebalance_below_one\\.prm.*Peridynamics/rebalance imbalance'?: is 0\\.9.*must be above 1")
shard_regression(pd_rebalance_interval_zero INPUT ${IN}/pd_rebalance_interval_zero.prm EXIT 2
                 REGEX "pd_rebalance_interval_zero\\.prm.*rebalance interval")
shard_regression(coupled_thin_layer INPUT ${IN}/coupled_thin_layer.prm EXIT 2
                 REGEX "Coupling/layer width'?: expected at least 2 horizons")
shard_regression(coupled_core_outside INPUT ${IN}/coupled_core_outside.prm EXIT 2
                 REGEX "Coupling'?: the peridynamic core lies outside the mesh")
shard_regression(coupled_coarse_mesh INPUT ${IN}/coupled_coarse_mesh.prm EXIT 2
                 REGEX "Mesh'?: cells of .* coarser than the layer")
shard_regression(coupled_material_core INPUT ${IN}/coupled_material_core.prm EXIT 0
                 REGEX "particles +2360 \\(.*mass +5\\.275 kg")
shard_regression(coupled_material_missing INPUT ${IN}/coupled_material_missing.prm EXIT 2
                 REGEX "Coupling/material ids'?: no cell of the mesh has one of these material ids")
shard_regression(coupled_boundary_on_core INPUT ${IN}/coupled_boundary_on_core.prm EXIT 2
                 REGEX "Boundary 0'?: its faces touch the peridynamic core")
shard_regression(coupled_hanging_nodes INPUT ${IN}/coupled_hanging_nodes.prm EXIT 0
                 REGEX "particles +1920 .*strong tie, [1-9][0-9]* hanging dofs.*mass +0\\.007536 kg")
shard_regression(coupled_overlap INPUT ${IN}/coupled_overlap.prm EXIT 2
                 REGEX "Body ball'?: overlaps the target mesh at the start")
# Lattice points on cell faces are kept once (counts from the geometry in the decks' comments).
shard_regression(pd_mesh_face_points INPUT ${IN}/pd_mesh_face_points.prm EXIT 0
                 REGEX "particles +4320 in 1 body,.*mass +0\\.004239 kg")
shard_regression(coupled_face_points INPUT ${CMAKE_SOURCE_DIR}/tests/validation/inputs/ranks_coupled_face_points.prm
                 EXIT 0 REGEX "particles +1080 \\(864 tied.*mass +0\\.004239 kg")
# The coupled tutorial runs as its README says (examples/coupled_bar).
shard_regression(example_coupled_bar INPUT ${CMAKE_SOURCE_DIR}/examples/coupled_bar/coupled_bar.prm EXIT 0
                 REGEX "particles +1920 \\(1664 tied.*probes\\.csv")
# The coupled plate impact tutorial (examples/coupled_plate_impact, about 1.5 minutes): label long.
# 32720 / 20784 are the counts the tutorial printed at commit a654029 (its README): a smoke test
# that the deck runs as documented, not an independent reference.
shard_regression(example_coupled_plate_impact
                 INPUT ${CMAKE_SOURCE_DIR}/examples/coupled_plate_impact/coupled_plate_impact.prm EXIT 0
                 REGEX "particles +32720 \\(20784 tied.*history\\.csv")
set_tests_properties(regression.example_coupled_plate_impact PROPERTIES LABELS "regression;long")

# Hardening (issue 12): each group in its own file.
include(${CMAKE_CURRENT_SOURCE_DIR}/hardening_run.cmake)    # time plan, signals, blow-up, sizes, messages
include(${CMAKE_CURRENT_SOURCE_DIR}/hardening_input.cmake)  # the input parser
include(${CMAKE_CURRENT_SOURCE_DIR}/hardening_mesh.cmake)   # gmsh files

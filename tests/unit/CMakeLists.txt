shard_add_gtest(unit.io LABELS unit SOURCES test_input.cc)
shard_add_gtest(unit.time LABELS unit SOURCES test_velocity_verlet.cc)
shard_add_gtest(unit.fem LABELS unit SOURCES test_elastic_far_field.cc ALSO_ON_TWO_RANKS)
shard_add_gtest(unit.output LABELS unit SOURCES test_output.cc ALSO_ON_TWO_RANKS)

# The constitutive library: Eigen only, single-point tests with GoogleTest's own main.
function(shard_add_material_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} shard_materials GTest::gtest GTest::gtest_main)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS "unit;validation" WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endfunction()
shard_add_material_test(unit.materials.jh2 test_jh2.cc)
shard_add_material_test(unit.materials.kinematics test_kinematics.cc)
shard_add_material_test(unit.materials.library test_material_library.cc)
shard_add_material_test(unit.materials.point_driver test_point_driver.cc)

# The peridynamic core (issue 4): Eigen only.
add_executable(unit.pd.particles test_pd_particles.cc)
target_link_libraries(unit.pd.particles shard_pd GTest::gtest GTest::gtest_main)
add_test(NAME unit.pd.particles COMMAND unit.pd.particles)
set_tests_properties(unit.pd.particles PROPERTIES LABELS unit)
shard_add_gtest(unit.particle_output LABELS unit SOURCES test_particle_output.cc)

function(shard_add_pd_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} shard_pd GTest::gtest GTest::gtest_main)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS unit WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endfunction()
shard_add_pd_test(unit.pd.correspondence test_pd_correspondence.cc)
# Two dimensions (issue 13): bond-based constants, plane stress and plane strain.
shard_add_pd_test(unit.pd.planar test_pd_planar.cc)
# Flaw statistics (issue 13): the Weibull factor of the breaking limits.
shard_add_pd_test(unit.pd.flaws test_pd_flaws.cc)
# The particle-field registry (issue 14): resize, permute, records, layout.
shard_add_pd_test(unit.pd.fields test_pd_fields.cc)
# The force-model registry (issue 14): names, declared fields, the PMB rule of one bond.
shard_add_pd_test(unit.pd.force_models test_pd_force_model.cc)
# Pre-cracks (issue 13): the crossing test against direct computations.
shard_add_pd_test(unit.pd.precrack test_pd_precrack.cc)
# The peridynamic system decomposed over MPI ranks against one rank (issue 4, "Parallel").
shard_add_gtest(unit.pd_mpi LABELS unit SOURCES test_pd_mpi.cc ALSO_ON_TWO_RANKS)
# Three ranks: the sample sort of pd::morton_partition with uneven buckets, and a rank whose
# neighbours are on both sides of the Morton curve.
add_test(NAME unit.pd_mpi.mpi3 COMMAND ${SHARD_MPIEXEC} ${SHARD_MPIEXEC_FLAGS} -np 3 $<TARGET_FILE:unit.pd_mpi>)
set_tests_properties(unit.pd_mpi.mpi3 PROPERTIES LABELS "unit;mpi" PROCESSORS 2
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# The coupled model (issue 5): blending, exact mass split, patch test, energy.
shard_add_gtest(unit.coupling LABELS unit SOURCES test_coupling.cc)
# The suite takes ~7 min on one core: three of its slowest groups run as their own CTest entries so
# that `ctest -j2` spreads it; unit.coupling runs the rest (and any test added later).
set(_coupling_layers "Coupling.HangingNodesInTheLayer:Coupling.EnergyOfAFreeVibration")
set(_coupling_waves "Coupling.WaveThroughTheLayersV3*")
set(_coupling_roles "Coupling.RebuildCorrectsTheChangedCellsOnly:Coupling.RestartAfterAChangeOfRoles")
set_tests_properties(unit.coupling PROPERTIES ENVIRONMENT
                     "GTEST_FILTER=-Long*:${_coupling_layers}:${_coupling_waves}:${_coupling_roles}")
foreach(_group layers waves roles)
  add_test(NAME unit.coupling.${_group} COMMAND unit.coupling --gtest_filter=${_coupling_${_group}})
  set_tests_properties(unit.coupling.${_group} PROPERTIES LABELS unit WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endforeach()
# The 10,000-step V5 runs under the 'long' label only.
add_test(NAME unit.coupling.long COMMAND unit.coupling --gtest_filter=Long*)
set_tests_properties(unit.coupling.long PROPERTIES LABELS "unit;long" WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
shard_add_gtest(unit.gmsh_check LABELS unit SOURCES test_gmsh_check.cc)

shard_add_gtest(unit.io LABELS unit SOURCES test_input.cc)
shard_add_gtest(unit.time LABELS unit SOURCES test_velocity_verlet.cc)
shard_add_gtest(unit.fem LABELS unit SOURCES test_elastic_far_field.cc ALSO_ON_TWO_RANKS)
shard_add_gtest(unit.output LABELS unit SOURCES test_output.cc ALSO_ON_TWO_RANKS)

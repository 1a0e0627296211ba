# Regression tests of issue 12 (hardening): see tests/regression/CMakeLists.txt.
# --- Corrupt gmsh files: exit 2 and a message naming the mesh file and the section -----------
# deal.II's GridIn::read_msh never returns on a file cut inside $PhysicalNames, and writes out of
# bounds ('double free or corruption', segfault) on an MSH 4.1 file cut inside $Entities or
# $Nodes; src/io/gmsh_check.cc refuses them before deal.II reads them. The corrupt files, made
# from the shipped meshes:
#   mesh_plate_2d_v2_cut_in_physical_names.msh  head -n 8 meshes/plate_2d_v2.msh (MSH 2.2: 3 of 6 names)
#   mesh_plate_2d_cut_in_physical_names.msh     head -n 9 meshes/plate_2d.msh (MSH 4.1: 4 of 6 names)
#   mesh_bar_3d_cut_in_entities.msh             head -c 562 meshes/bar_3d.msh (MSH 4.1: cut inside the
#                                               20th of 27 entities, line 35)
#   mesh_bar_3d_cut_in_nodes.msh                head -c 7188 meshes/bar_3d.msh (MSH 4.1: cut inside a
#                                               coordinate line of $Nodes, line 536)
# (deal.II 9.4.1 alone: the first two never return, the last two segfault or throw depending on
# the uninitialised values it reads past the end.)
# The decks are gmsh_plate_2d.prm and gmsh_bar_3d.prm with the file replaced.
shard_regression(mesh_v22_cut_in_physical_names COMMAND check INPUT ${IN}/mesh_plate_2d_v2_cut_in_physical_names.prm
                 EXIT 2 REGEX "mesh_plate_2d_v2_cut_in_physical_names\\.msh: key 'Mesh/file': \\$PhysicalNames \\(line 5\\): 6 physical names cannot fit in the [0-9]+ bytes left")
shard_regression(mesh_v41_cut_in_physical_names COMMAND check INPUT ${IN}/mesh_plate_2d_cut_in_physical_names.prm
                 EXIT 2 REGEX "mesh_plate_2d_cut_in_physical_names\\.msh: key 'Mesh/file': \\$PhysicalNames \\(line 9\\): the file ends after 4 of the 6 physical names")
shard_regression(mesh_v41_cut_in_entities COMMAND check INPUT ${IN}/mesh_bar_3d_cut_in_entities.prm
                 EXIT 2 REGEX "mesh_bar_3d_cut_in_entities\\.msh: key 'Mesh/file': \\$Entities \\(line 15\\): 27 entities cannot fit in the [0-9]+ bytes left")
shard_regression(mesh_v41_cut_in_nodes COMMAND check INPUT ${IN}/mesh_bar_3d_cut_in_nodes.prm
                 EXIT 2 REGEX "mesh_bar_3d_cut_in_nodes\\.msh: key 'Mesh/file': \\$Nodes \\(line 536\\): expected 3 values \\(the coordinates x, y, z\\), found 1")

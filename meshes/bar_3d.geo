// Shard test mesh: 3D bar, 100 x 5 x 5 mm (coordinates in mm; use length scale = 0.001).
// Structured transfinite hexahedral mesh, 40 x 2 x 2 cells (160 hex8).
L = 100; W = 5; H = 5;
nx = 40; ny = 2; nz = 2;

Point(1) = {0, 0, 0}; Point(2) = {L, 0, 0}; Point(3) = {L, W, 0}; Point(4) = {0, W, 0};
Point(5) = {0, 0, H}; Point(6) = {L, 0, H}; Point(7) = {L, W, H}; Point(8) = {0, W, H};

Line(1) = {1, 2}; Line(2) = {2, 3}; Line(3) = {3, 4}; Line(4) = {4, 1};   // z = 0
Line(5) = {5, 6}; Line(6) = {6, 7}; Line(7) = {7, 8}; Line(8) = {8, 5};   // z = H
Line(9) = {1, 5}; Line(10) = {2, 6}; Line(11) = {3, 7}; Line(12) = {4, 8}; // along z

// Loops oriented so that surface normals point out of the bar.
Curve Loop(1) = {9, -8, -12, 4};   Plane Surface(1) = {1}; // x = 0
Curve Loop(2) = {2, 11, -6, -10};  Plane Surface(2) = {2}; // x = L
Curve Loop(3) = {1, 10, -5, -9};   Plane Surface(3) = {3}; // y = 0
Curve Loop(4) = {12, -7, -11, 3};  Plane Surface(4) = {4}; // y = W
Curve Loop(5) = {-4, -3, -2, -1};  Plane Surface(5) = {5}; // z = 0
Curve Loop(6) = {5, 6, 7, 8};      Plane Surface(6) = {6}; // z = H
Surface Loop(1) = {1, 2, 3, 4, 5, 6};
Volume(1) = {1};

Transfinite Curve {1, 3, 5, 7} = nx + 1;
Transfinite Curve {2, 4, 6, 8} = ny + 1;
Transfinite Curve {9, 10, 11, 12} = nz + 1;
Transfinite Surface {1:6};
Recombine Surface {1:6};
Transfinite Volume {1};

Physical Volume("bar", 1) = {1};
Physical Surface("xmin", 1) = {1};
Physical Surface("xmax", 2) = {2};
Physical Surface("ymin", 3) = {3};
Physical Surface("ymax", 4) = {4};
Physical Surface("zmin", 5) = {5};
Physical Surface("zmax", 6) = {6};

Mesh.ElementOrder = 1;
Mesh.SaveAll = 0;

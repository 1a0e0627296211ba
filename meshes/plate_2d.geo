// Shard test mesh: 2D plate, 50 x 20 mm (coordinates in mm; use length scale = 0.001).
// Structured quadrilateral mesh, 20 x 8 cells (160 quad4), two materials split at x = 25 mm.
// Both halves share the interface curve 7, so the mesh is conforming across it.
L = 50; H = 20; Xm = 25;
nx = 10; ny = 8;   // cells per half in x, cells in y

Point(1) = {0, 0, 0}; Point(2) = {Xm, 0, 0}; Point(3) = {L, 0, 0};
Point(4) = {L, H, 0}; Point(5) = {Xm, H, 0}; Point(6) = {0, H, 0};

Line(1) = {1, 2}; Line(2) = {2, 3};   // y = 0
Line(3) = {3, 4};                     // x = L
Line(4) = {4, 5}; Line(5) = {5, 6};   // y = H
Line(6) = {6, 1};                     // x = 0
Line(7) = {2, 5};                     // interface x = Xm

Curve Loop(1) = {1, 7, 5, 6};  Plane Surface(1) = {1}; // x in [0, Xm]
Curve Loop(2) = {2, 3, 4, -7}; Plane Surface(2) = {2}; // x in [Xm, L]

Transfinite Curve {1, 2, 4, 5} = nx + 1;
Transfinite Curve {3, 6, 7} = ny + 1;
Transfinite Surface {1} = {1, 2, 5, 6};
Transfinite Surface {2} = {2, 3, 4, 5};
Recombine Surface {1, 2};

Physical Surface("material1", 1) = {1};
Physical Surface("material2", 2) = {2};
Physical Curve("xmin", 1) = {6};
Physical Curve("xmax", 2) = {3};
Physical Curve("ymin", 3) = {1, 2};
Physical Curve("ymax", 4) = {4, 5};

Mesh.ElementOrder = 1;
Mesh.SaveAll = 0;

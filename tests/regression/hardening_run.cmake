# Regression tests of issue 12 (hardening): see tests/regression/CMakeLists.txt.

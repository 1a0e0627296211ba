# Regression tests of issue 12 (hardening): see tests/regression/CMakeLists.txt.
# The input parser (src/io/input.cc): every deck here crashed, hung, failed with exit 1 or was
# silently misread before; now each is exit 2 with a message naming the file, the key or line,
# and what was expected. The decks are tests/regression/inputs/input_*.

# --- include statements (deal.II recursed without a limit) --------------------------------------
shard_regression(input_include_self COMMAND check INPUT ${IN}/input_include_self.prm EXIT 2
                 REGEX "input_include_self\\.prm: line 5: 'include input_include_self\\.prm' makes a cycle: [^\n]*input_include_self\\.prm includes [^\n]*input_include_self\\.prm \\(line 5\\)")
shard_regression(input_include_mutual COMMAND check INPUT ${IN}/input_include_mutual_a.prm EXIT 2
                 REGEX "input_include_mutual_a\\.prm: line 2 of [^\n]*input_include_mutual_b\\.prm: 'include input_include_mutual_a\\.prm' makes a cycle: .*mutual_a\\.prm includes .*mutual_b\\.prm \\(line 5\\), which includes .*mutual_a\\.prm \\(line 2\\)")
# A relative include is resolved against the including file's folder (the test runs elsewhere).
shard_regression(input_include_ok COMMAND check INPUT ${IN}/input_include_ok.prm EXIT 0 REGEX "mesh +4 cells, 3D")

# --- JSON nested too deep for boost's recursive parser (generated: 100000 levels, 600 kB) -------
string(REPEAT "{\"a\": " 100000 deep_open)
string(REPEAT "}" 100000 deep_close)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/input_json_deep.json "${deep_open}1${deep_close}\n")
shard_regression(input_json_deep COMMAND check INPUT ${CMAKE_CURRENT_BINARY_DIR}/input_json_deep.json EXIT 2
                 REGEX "input_json_deep\\.json: line 1: JSON nested deeper than 64 levels")

# --- A key, subsection or JSON member given twice (the last silently won) -----------------------
shard_regression(input_duplicate_key COMMAND check INPUT ${IN}/input_duplicate_key.prm EXIT 2
                 REGEX "input_duplicate_key\\.prm: key 'Material 1/density': set twice, at line 6 and at line 9")
shard_regression(input_duplicate_section COMMAND check INPUT ${IN}/input_duplicate_section.prm EXIT 2
                 REGEX "input_duplicate_section\\.prm: key 'Material 1': subsection opened twice, at line 5 and at line 10")
shard_regression(input_duplicate_member COMMAND check INPUT ${IN}/input_duplicate_member.json EXIT 2
                 REGEX "input_duplicate_member\\.json: key 'Problem': member given twice in one object, at line 2 and at line 4")

# --- Boundary and Probe subsections in a pd run (silently ignored) ------------------------------
shard_regression(input_pd_boundary COMMAND check INPUT ${IN}/input_pd_boundary.prm EXIT 2
                 REGEX "input_pd_boundary\\.prm: key 'Boundary 1': model = pd has no mesh boundary.*'Particle set <name>'")
shard_regression(input_pd_probe COMMAND check INPUT ${IN}/input_pd_probe.prm EXIT 2
                 REGEX "input_pd_probe\\.prm: key 'Probe centre': model = pd records no probes")

# --- JSON text that would change the .prm statements --------------------------------------------
shard_regression(input_json_newline COMMAND check INPUT ${IN}/input_json_newline.json EXIT 2
                 REGEX "input_json_newline\\.json: key 'Output/folder': a line break in a JSON value is not allowed")
shard_regression(input_json_hash COMMAND check INPUT ${IN}/input_json_hash.json EXIT 2
                 REGEX "input_json_hash\\.json: key 'Problem/title': '#' in a JSON value is not allowed")

# --- Numbers the parser converts: subnormal (std::out_of_range, exit 1), huge in messages -------
shard_regression(input_subnormal_override COMMAND check INPUT ${IN}/input_subnormal_override.prm EXIT 2
                 REGEX "input_subnormal_override\\.prm: key 'Material 1/parameters \\(D1\\)': '1e-320' is below the smallest normal double")
shard_regression(input_huge_negative COMMAND check INPUT ${IN}/input_huge_negative.prm EXIT 2
                 REGEX "input_huge_negative\\.prm: key 'Material 1/density': expected a positive number, got -1e\\+308[\r\n]")

# --- Further hostile decks ----------------------------------------------------------------------
shard_regression(input_empty COMMAND check INPUT ${IN}/input_empty.prm EXIT 2
                 REGEX "input_empty\\.prm: the input holds no statement")
shard_regression(input_nul COMMAND check INPUT ${IN}/input_nul.prm EXIT 2
                 REGEX "input_nul\\.prm: line 1: control character 0x00 at column 1")
shard_regression(input_unterminated COMMAND check INPUT ${IN}/input_unterminated.prm EXIT 2
                 REGEX "input_unterminated\\.prm: line 5: subsection 'Material 1' has no 'end'")
shard_regression(input_end_without_subsection COMMAND check INPUT ${IN}/input_end_without_subsection.prm EXIT 2
                 REGEX "input_end_without_subsection\\.prm: line 5: 'end' without an open subsection")
shard_regression(input_brace_value COMMAND check INPUT ${IN}/input_brace_value.prm EXIT 2
                 REGEX "input_brace_value\\.prm: key 'Problem/end time': line 4: '\\{' is not allowed in a value")

# Otter's ASSIGNMENT CONFIG, added by grading/release.py to every notebook with exercises
# (`name` is set to the notebook's file stem). Keys: https://otter-grader.readthedocs.io
run_tests: false        # make test already runs every solution against all its tests (nbval)
export_cell: false      # students hand in the .ipynb itself; no PDF/zip export (needs LaTeX)
init_cell: true         # the release starts with `grader = otter.Notebook(...)`
check_all_cell: false
generate: true          # build the autograder zip that `otter run` and Gradescope use
tests:
  files: false          # visible tests live in the student notebook's metadata

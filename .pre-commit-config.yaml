# The checks `make lint` runs, for contributors who use pre-commit (https://pre-commit.com):
#   pip install pre-commit && pre-commit install
# Each hook calls the project's own venv, so the versions are the lock's.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (package, tests, scripts, notebooks)
        entry: .venv/bin/ruff check ilcourse tests benchmarks grading hub deploy book tools templates notebooks
        language: system
        pass_filenames: false
        types: [python]
      - id: notebooks-without-outputs
        name: notebooks are committed without outputs
        entry: make notebooks-clean
        language: system
        pass_filenames: false
        files: ^notebooks/.*\.ipynb$
      - id: import-linter
        name: import-linter (the layers and the algorithm edges)
        entry: .venv/bin/lint-imports --no-logo --cache-dir artifacts/.import_linter_cache
        language: system
        pass_filenames: false
        types: [python]
      - id: mypy
        name: mypy (the package)
        entry: .venv/bin/mypy ilcourse
        language: system
        pass_filenames: false
        types: [python]

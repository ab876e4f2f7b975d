# pre-commit install: these run on every commit (CONTRIBUTING.md). CI runs the same ruff and mypy checks in
# .ci/run.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8
    hooks:
      - id: ruff
      - id: ruff-format
        args: [--check]
  - repo: https://github.com/pre-commit/pre-commit-hooks
    rev: v5.0.0
    hooks:
      - id: check-added-large-files
        args: [--maxkb=2048]
      - id: check-yaml
        exclude: ^tests/
      - id: end-of-file-fixer
      - id: trailing-whitespace
  # mypy reads the types of marl_land's dependencies: it runs in the environment marl_land is installed in
  # (`pip install -e ".[test]"`), not in an isolated hook environment.
  - repo: local
    hooks:
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]

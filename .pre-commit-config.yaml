# pre-commit install: these run on every commit (CONTRIBUTING.md). CI runs the same ruff checks in .ci/run.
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

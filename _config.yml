# Jupyter Book 1.x configuration of the sphcourse handout.
title: "sphcourse: Smoothed Particle Hydrodynamics, step by step"
author: "the sphcourse authors"
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [_build, "**.ipynb_checkpoints", README.md, "benchmarks/**", "tests/**", ".ci/**", "report/**",
                   ".venv/**", "venv/**", "**/site-packages/**"]   # a virtual environment made here

execute:
  # Every notebook is run on every build, so a stale or broken notebook cannot hide.
  execute_notebooks: force
  timeout: 300
  allow_errors: false
  stderr_output: remove-warn

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - substitution

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  use_multitoc_numbering: true
  home_page_in_navbar: true

launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  jupyterhub_url: ""
  thebe: false
  colab_url: ""

latex:
  latex_documents:
    targetname: sphcourse.tex

sphinx:
  extra_extensions:
    - sphinx_exercise
    - offline_assets
    - student_downloads        # the student version of each chapter (and a zip of all) in _student/
  local_extensions:
    offline_assets: book/_ext
    student_downloads: book/_ext
  config:
    nb_merge_streams: true
    suppress_warnings: ["mystnb.unknown_mime_type"]

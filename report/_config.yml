# Jupyter Book 1.x configuration of the lab report templates (builds without a network).
#   python -m sphcourse figures project1 report/figures/project1 --run runs/viscous   # from your runs
#   python -m sphcourse figures project2 report/figures/project2 --run runs/p2
#   jupyter-book build report/                    # HTML: report/_build/html/index.html
#   jupyter-book build report/ --builder latex    # LaTeX: report/_build/latex/report.tex
title: "SPH lab reports"
author: "Your Name"
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [_build, "figures/**", "_ext/**", README.md]

execute:
  execute_notebooks: "off"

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
  home_page_in_navbar: true

launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  jupyterhub_url: ""
  thebe: false
  colab_url: ""

latex:
  latex_documents:
    targetname: report.tex

sphinx:
  extra_extensions:
    - report_math
  local_extensions:
    report_math: _ext
  config:
    numfig: true
    math_numfig: true
    numfig_secnum_depth: 0

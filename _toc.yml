format: jb-book
root: book/intro
parts:
  - caption: Getting started
    chapters:
      - file: book/how_to_use
      - file: book/instructor
      - file: book/project1
      - file: book/project2
  - caption: Project 1 — the Sod shock tube
    numbered: true
    chapters:
      - file: notebooks/01_kernels
      - file: notebooks/02_neighbour_search
      - file: notebooks/03_choosing_a_kernel
      - file: notebooks/04_sph_equations
      - file: notebooks/05_no_viscosity
      - file: notebooks/06_viscosity
      - file: notebooks/07_exact_solution
      - file: notebooks/08_accuracy_cost
  - caption: Project 2 — planetary collisions
    numbered: true
    chapters:
      - file: notebooks/09_gravity
      - file: notebooks/10_building_a_planet
      - file: notebooks/11_planetary_collisions
  - caption: Going further
    numbered: true
    chapters:
      - file: notebooks/12_hard_cases
      - file: notebooks/13_whole_solver
  - caption: Reference
    chapters:
      - file: book/performance
      - file: book/beyond_laptop
      - file: book/architecture
      - file: book/references

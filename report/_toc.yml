# The report kit: a page on how to use it, then one template per project.
# For a PDF of one report only, remove the other from the list.
format: jb-book
root: index
chapters:
  - file: project1
  - file: project2

# conda / mamba environment, also used by Binder (it builds this file, then installs the package).
# The exact versions every student of a class gets are in requirements/lock.txt (pip installs it).
name: ilcourse
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r requirements/lock.txt
      - -e .

# fsi_dlm on the official FEniCSx image (dolfinx 0.11, PETSc with MUMPS, MPICH).
#
#   docker build -t fsi_dlm .
#   docker run --rm -v "$PWD/results:/fsi_dlm/results" fsi_dlm          # the demo
#   docker run --rm fsi_dlm python3 -m pytest -q tests                   # tests, serial
#   docker run --rm fsi_dlm mpirun -n 2 python3 -m mpi4py -m pytest -q tests -x
#
# Same steps as the local set-up (Makefile), less the `wheels` extra: the image
# already has dolfinx (in its /dolfinx-env venv, first on PATH), so only the
# project and its test tools are installed.  The install is editable, as
# locally: `python3 -m pytest` run in /fsi_dlm puts the source tree first on
# sys.path, and only the editable finder maps the fsi_dlm.forms package (which
# lives in forms/) there.  This file has not been built here (no Docker engine).
FROM ghcr.io/fenics/dolfinx/dolfinx:v0.11.0

ENV OMP_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1 \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /fsi_dlm
COPY . /fsi_dlm
RUN python3 -m pip install --no-cache-dir -e ".[test]" && \
    python3 -c "import fsi_dlm, dolfinx; print('fsi_dlm', fsi_dlm.__version__, 'dolfinx', dolfinx.__version__)"

CMD ["mpirun", "-n", "2", "python3", "demos/channel_bar.py"]

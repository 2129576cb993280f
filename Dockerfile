# fem_band on Debian 13's own FEniCSx stack (dolfinx 0.9, PETSc/SLEPc 3.22,
# Open MPI), with nothing from PyPI.
#
#   docker build -t fem_band .
#   docker run --rm fem_band                      # the main job (scripts/run-main)
#   docker run --rm fem_band scripts/run-tests    # the test suite
#
# scripts/check-image replays this file step by step in a debootstrapped
# Debian 13 root (no Docker engine needed) and runs the suite there; it
# understands FROM debian:<suite>, ARG, ENV, WORKDIR, USER, COPY [--chown],
# RUN (shell form), CMD, LABEL. Keep to those instructions.
FROM debian:trixie

ENV DEBIAN_FRONTEND=noninteractive \
    LANG=C.UTF-8

# The one package list, shared with scripts/check-image.
COPY docker/debian-packages.txt /tmp/debian-packages.txt
RUN apt-get update \
 && sed -e 's/#.*//' /tmp/debian-packages.txt | xargs apt-get install -y --no-install-recommends \
 && apt-get clean \
 && rm -rf /var/lib/apt/lists/* /tmp/debian-packages.txt

RUN useradd --create-home --uid 1000 --shell /bin/bash fem

# The project: editable install into Debian's Python, no PyPI (pip --no-index
# --no-deps); owned by the non-root user so tests can write caches and output.
COPY . /opt/fem_band
RUN sh /opt/fem_band/docker/install-project.sh /opt/fem_band fem:fem

USER fem
WORKDIR /opt/fem_band
# scripts/env.sh: use this Python and its system packages, make no venv.
# Open MPI runs on this one node: shared memory only (its TCP transport
# otherwise warns about unreachable interface pairs on every launch).
ENV FEM_BAND_SYSTEM_PYTHON=/usr/bin/python3 \
    MPLBACKEND=Agg \
    OMPI_MCA_btl=^tcp

CMD ["scripts/run-main"]

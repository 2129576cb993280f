"""Check the Docker image recipe without a Docker engine.

Replays /Dockerfile step by step in a Debian root made with debootstrap, then
runs the test suite in it as the image's (non-root) user, the way
`docker run IMAGE scripts/run-tests` would, and checks `mpirun -n 2` there.
Exit status: 0 when every step and the suite passed, non-zero otherwise.

Why replay the Dockerfile instead of keeping a second recipe: what is tested
is then exactly what `docker build` runs (same RUN lines, same package list
docker/debian-packages.txt, same docker/install-project.sh).

Supported instructions: FROM debian:<suite>[-slim], ARG, ENV, LABEL, WORKDIR,
USER, COPY [--chown=u:g] (context paths, .dockerignore honoured), RUN (shell
form), CMD, ENTRYPOINT (exec or shell form). Anything else is an error.

Layer cache: the steps before the first `COPY .` (the whole build context)
form the base; their text and the content of the files they copy give a key,
and the finished base root is kept at $FEM_BAND_IMAGE_CACHE/<key>/root
(default /var/cache/fem_band-image). A later run with the same key mounts an
overlay on that root and only replays the project steps (COPY ., install).

The Debian mirror is the one the host's apt sources already name (read at run
time from /etc/apt/sources.list and /etc/apt/sources.list.d/), or
$FEM_BAND_DEBIAN_MIRROR. Needs root (debootstrap, chroot, mount); installs
debootstrap with apt-get when it is missing. Every mount is undone on exit,
on failure and on SIGINT/SIGTERM/SIGHUP too.

Usage: scripts/check-image [--rebuild] [--keep] [--run-cmd] [--no-tests]
                           [--shell] [-- COMMAND...]
  COMMAND (default: scripts/run-tests) runs like `docker run IMAGE COMMAND`.
"""

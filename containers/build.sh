#!/usr/bin/env bash
# Build the container images of the rules (containers/<family>.Dockerfile) with podman, from a
# local base: no image registry is needed, only Debian's archive and PyPI.
#
#   containers/build.sh [FAMILY...]         # the base, then the images (default: all four)
#   containers/build.sh --sif DIR [FAMILY...]
#        # also convert each image for `snakemake --sdm apptainer --apptainer-prefix DIR`
#        # (needs apptainer): DIR/<md5 of the image's docker:// URL>.simg is where
#        # Snakemake looks for the image of a `container:` directive before it pulls one
#   containers/build.sh --list              # family, image, the rules' URL, its .simg name
#
# The base, localhost/capture4d/base:bookworm, is a Debian 12 root made with mmdebstrap
# (minbase, Python 3.11 with venv) and imported into podman; each Dockerfile installs its
# family's pinned wheels (the versions of uv.lock) into /opt/capture4d on top. Run as root.
# PODMAN_OPTS goes to every `podman build`, for machines that need it (README: on a
# sandbox without CAP_SYS_RESOURCE and with hybrid cgroups, runc and lower ulimits).
set -euo pipefail
cd "$(dirname "$0")/.."

VERSION=$(sed -n 's/^VERSION = "\(.*\)"$/\1/p' rules/common.smk)
BASE=localhost/capture4d/base:bookworm
FAMILIES=(demo scene human sim spectacularai)
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}

url() { echo "docker://capture4d/$1:$VERSION"; }  # as rules/common.smk's CONTAINER writes it
simg() { echo "$(printf %s "$(url "$1")" | md5sum | cut -d' ' -f1).simg"; }

sif=
if [[ ${1:-} == --list ]]; then
  for family in "${FAMILIES[@]}"; do
    echo "$family localhost/capture4d/$family:$VERSION $(url "$family") $(simg "$family")"
  done
  exit 0
fi
if [[ ${1:-} == --sif ]]; then
  sif=$(mkdir -p "$2" && cd "$2" && pwd)
  shift 2
  command -v apptainer >/dev/null || { echo "$0: --sif needs apptainer" >&2; exit 1; }
fi
families=("$@")
((${#families[@]})) || families=("${FAMILIES[@]}")
for tool in podman mmdebstrap; do
  command -v "$tool" >/dev/null || { echo "$0: $tool not found (apt-get install podman mmdebstrap)" >&2; exit 1; }
done

if ! podman image exists "$BASE"; then
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  echo "build.sh: $BASE from $MIRROR (mmdebstrap)" >&2
  mmdebstrap --variant=minbase --include=python3.11,python3.11-venv,ca-certificates \
    bookworm "$work/base.tar" "$MIRROR"
  podman import --change 'CMD ["/bin/bash"]' "$work/base.tar" "$BASE"
fi

for family in "${families[@]}"; do
  image=localhost/capture4d/$family:$VERSION
  echo "build.sh: $image" >&2
  # Host networking: apt and pip reach the archive and PyPI without a container network;
  # they trust the host's certificate store (a site's own CA included), as ./run does.
  # shellcheck disable=SC2086
  podman build ${PODMAN_OPTS:-} --network host --build-arg "BASE=$BASE" \
    --volume /etc/ssl/certs/ca-certificates.crt:/etc/ssl/certs/ca-certificates.crt:ro \
    --build-arg PIP_CERT=/etc/ssl/certs/ca-certificates.crt -f "containers/$family.Dockerfile" -t "$image" containers
  if [[ -n $sif ]]; then
    podman save --format docker-archive -o "$sif/$family.tar" "$image"
    apptainer build --force "$sif/$(simg "$family")" "docker-archive://$sif/$family.tar"
    rm -f "$sif/$family.tar"
  fi
done

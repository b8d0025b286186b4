#!/usr/bin/env bash
# Validates the shipped Kubernetes manifests against the Kubernetes API schemas (strict: unknown
# fields are errors) with kubernetes-validate from PyPI, whose schemas ship inside the package, so
# no cluster and no network are needed:
#
#   bash deploy/k8s/check.sh [PYTHON_WITH_KUBERNETES_VALIDATE]
#
# It also checks that the validator rejects a manifest with a misspelt field, so a validator that
# passes everything would fail this check.
set -euo pipefail
cd "$(dirname "$0")"
PY=${1:-python3}
VERSION=1.33.0
"$PY" -m kubernetes_validate --version >/dev/null 2>&1 || {
    echo "k8s check: kubernetes-validate missing for $PY (pip install kubernetes-validate)" >&2
    exit 1
}
"$PY" -m kubernetes_validate --strict --quiet -k "$VERSION" batch-job.yaml batch-merge-job.yaml
bad=$(mktemp --suffix=.yaml)
trap 'rm -f "$bad"' EXIT
sed 's/completionMode:/completionMod:/' batch-job.yaml >"$bad"
grep -q completionMod: "$bad" || { echo "k8s check: the mutation did not apply" >&2; exit 1; }
if "$PY" -m kubernetes_validate --strict --quiet -k "$VERSION" "$bad" >/dev/null 2>&1; then
    echo "k8s check: the validator accepted a misspelt field" >&2
    exit 1
fi
echo "k8s check: OK: batch-job.yaml and batch-merge-job.yaml valid against Kubernetes $VERSION (strict); a misspelt field is rejected"

# SPDX-License-Identifier: Apache-2.0
"""Reproductions of the paper's experiments (section 4) with CSV, JSON and PNG outputs."""

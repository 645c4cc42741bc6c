# SPDX-License-Identifier: Apache-2.0
"""MuJoCo stand-in for the Rizon arm; no rclpy in this package's simulator modules."""

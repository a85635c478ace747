"""PUMA 560 description: URDF of joints 1-3 and the state publisher (/tf, /robot_description)."""

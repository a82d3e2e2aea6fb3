"""Run parameters: the schema, params files and presets, ``-p`` overrides, ROS descriptors."""

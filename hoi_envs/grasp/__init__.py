"""Grasp references: the data format, physics grasp synthesis and its cache, hand poses."""

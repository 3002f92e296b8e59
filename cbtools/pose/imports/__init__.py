"""A user's own data as a pose log: the stage import-images turns a folder of annotated images
(MPII-style JSON, Appendix A) and an optional IMU CSV into the log shape of a collection (§2.5),
reporting every image it skips (importer.py)."""

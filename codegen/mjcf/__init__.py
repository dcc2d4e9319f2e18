"""mjcf - MuJoCo's MJCF format, both ways: importer.py reads a model into a mechanism file, exporter.py writes one.

settings.py classifies every MuJoCo setting as modelled, refused, noted or no-op; forms.py holds the
import's recognised joint and equality forms; sources.py lists the files MuJoCo reads for a model.
"""

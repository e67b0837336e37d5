"""Georeferencing: trajectory bearing, UTM, tree positions beside the track, maps."""

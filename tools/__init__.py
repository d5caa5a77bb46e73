"""Developer and CI tooling for the piezo-abs project (not part of the installed runtime)."""

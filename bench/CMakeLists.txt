# bench: see docs/ and DESIGN.md. Targets are added by the issues that build this module.

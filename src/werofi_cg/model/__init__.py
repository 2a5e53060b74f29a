"""The compiled model: build (gcc), load (manifest, CasADi functions), simulate, measure a swim."""

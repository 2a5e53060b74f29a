"""The paper's comparison (Sec. V, Fig. 10-12) in the model, for any designs: ``python -m werofi_cg.compare``."""

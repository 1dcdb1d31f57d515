"""The derivation report: document model, build and cache, figures and sections."""

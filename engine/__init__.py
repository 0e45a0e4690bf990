"""The engine: diagram model, loader, validation, compiler, simulator, results, analysis."""

"""FMU exchange: export blocks as FMI co-simulation FMUs, import FMUs as blocks."""

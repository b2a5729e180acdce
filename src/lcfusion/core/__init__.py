"""The pure core of lcfusion: maths and data types only, no I/O and no heavy frameworks."""

/* FMI 3.0 entry points: see below. */

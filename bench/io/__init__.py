"""What a run reads and writes besides its report: EXR and PNG images, and the stored reference renders."""

"""Speed: one control update against iLQR and Crocoddyl, and scaling with horizon and model size (``nvc-pin bench``)."""

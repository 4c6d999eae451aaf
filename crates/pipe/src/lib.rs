//! laserprof-pipe: Pipe scan records, rings, centroids, pose estimate, transforms, ovality and chapter-3 error models.

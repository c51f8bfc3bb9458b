vq study tests/data/astronaut_face_181x241.png tests/data/camera.png tests/data/coins.png \
    tests/data/brick.png --generators corner,keypoint --sweep corner.min_distance=1,10 \
    --centroidal 0,3 --out sweep/

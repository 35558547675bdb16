find_package(TinyGLTF REQUIRED)

add_library(r2m_scene STATIC
  scene.cpp camera_projection.cpp specular.cpp
  loader.cpp yaml_fields.cpp asset_files.cpp material_reader.cpp material_checks.cpp
  obj_loader.cpp mtl_materials.cpp polygon.cpp gltf_loader.cpp gltf_accessors.cpp gltf_materials.cpp primitives.cpp scene_checks.cpp
  scene_source.cpp camera_feed.cpp)
target_link_libraries(r2m_scene PUBLIC r2m_deps r2m_graph PRIVATE tinyobjloader::tinyobjloader TinyGLTF::TinyGLTF)
# glm/gtx (quaternion helpers) is marked experimental; the scene model relies on it.
target_compile_definitions(r2m_scene PUBLIC GLM_ENABLE_EXPERIMENTAL)

r2m_test(r2m_scene_test SOURCES scene_test.cpp LIBS r2m_scene)
r2m_test(r2m_gltf_test SOURCES gltf_test.cpp LIBS r2m_scene)
# The test compares the committed walker figure with tests/walker_figure.h's output byte for byte:
# without contraction into FMAs (which gcc and clang decide differently) both compilers give
# the same bits, so the Release and the sanitizer builds agree with the committed file.
target_compile_options(r2m_gltf_test PRIVATE -ffp-contract=off)
r2m_test(r2m_polygon_test SOURCES polygon_test.cpp LIBS r2m_scene)
r2m_test(r2m_material_test SOURCES material_test.cpp LIBS r2m_scene)

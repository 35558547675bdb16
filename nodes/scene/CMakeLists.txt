find_package(TinyGLTF REQUIRED)

add_library(r2m_scene STATIC
  scene.cpp camera_projection.cpp specular.cpp
  loader.cpp yaml_fields.cpp asset_files.cpp material_reader.cpp material_checks.cpp
  obj_loader.cpp mtl_materials.cpp polygon.cpp gltf_loader.cpp primitives.cpp scene_checks.cpp
  scene_source.cpp camera_feed.cpp)
target_link_libraries(r2m_scene PUBLIC r2m_deps r2m_graph PRIVATE tinyobjloader::tinyobjloader TinyGLTF::TinyGLTF)
# glm/gtx (quaternion helpers) is marked experimental; the scene model relies on it.
target_compile_definitions(r2m_scene PUBLIC GLM_ENABLE_EXPERIMENTAL)

r2m_test(r2m_scene_test SOURCES scene_test.cpp LIBS r2m_scene)
r2m_test(r2m_gltf_test SOURCES gltf_test.cpp LIBS r2m_scene)
r2m_test(r2m_polygon_test SOURCES polygon_test.cpp LIBS r2m_scene)
r2m_test(r2m_material_test SOURCES material_test.cpp LIBS r2m_scene)

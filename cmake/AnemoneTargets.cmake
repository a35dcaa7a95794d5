# Helpers shared by every target of the project.

# anemone_warnings(TARGET): the project's warning set, clean by policy.
function(anemone_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow)
  target_compile_features(${target} PUBLIC cxx_std_20)
endfunction()

# anemone_library(NAME [EXCLUDE files...] PUBLIC deps... PRIVATE deps...): one library per
# folder, sources in src/ (but the EXCLUDE files, named relative to src/: the parts of an optional
# feature that is off, or of another architecture), public headers in include/anemone/NAME/,
# with the alias anemone::NAME.
function(anemone_library name)
  cmake_parse_arguments(ARG "" "" "EXCLUDE;PUBLIC;PRIVATE" ${ARGN})
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
  foreach(excluded IN LISTS ARG_EXCLUDE)
    list(REMOVE_ITEM sources "${CMAKE_CURRENT_SOURCE_DIR}/src/${excluded}")
  endforeach()
  if(NOT sources)
    # A folder whose library has no sources yet: headers only.
    add_library(anemone_${name} INTERFACE)
    add_library(anemone::${name} ALIAS anemone_${name})
    target_include_directories(anemone_${name} INTERFACE "${CMAKE_CURRENT_SOURCE_DIR}/include")
    target_link_libraries(anemone_${name} INTERFACE ${ARG_PUBLIC})
    target_compile_features(anemone_${name} INTERFACE cxx_std_20)
    return()
  endif()
  add_library(anemone_${name} STATIC ${sources})
  add_library(anemone::${name} ALIAS anemone_${name})
  target_include_directories(anemone_${name} PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include"
                                             PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/src")
  target_link_libraries(anemone_${name} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
  anemone_warnings(anemone_${name})
endfunction()

# The layering rule of the source tree, checked on the quoted #include lines of every source:
#
#   common <- solver <- {inverse <- uq, fidelity, pept} <- app, fuzz
#
# A folder may include its own headers and those of the folders to its left; a folder outside
# solver/ may include only the solver's public headers (solver/public_headers.txt), never its
# internals. The allowed arrows form no cycle, so a tree that passes has no folder cycle.
#
#   cmake -DROOT=<source root> -P cmake/check_includes.cmake
#   cmake -DROOT=<source root> -DFIXTURES=<dir> -P cmake/check_includes.cmake
#
# With FIXTURES, only the files under FIXTURES/<folder>/ are checked, each as if it were in
# <folder>/ (the test that the check finds violations). Every violation prints one line
#   layering: FILE:LINE: folder 'F' includes 'HEADER' (...)
# and the script exits with an error; a clean tree prints the folder arrows it saw.
cmake_minimum_required(VERSION 3.25)
if(NOT ROOT)
  message(FATAL_ERROR "check_includes.cmake: -DROOT=<source root> is required")
endif()

get_filename_component(ROOT ${ROOT} REALPATH)
if(FIXTURES)
  get_filename_component(FIXTURES ${FIXTURES} REALPATH)
endif()

set(folders common solver inverse uq fidelity pept app fuzz)
set(allowed_common common)
set(allowed_solver solver common)
set(allowed_inverse inverse solver common)
set(allowed_uq uq inverse solver common)
set(allowed_fidelity fidelity solver common)
set(allowed_pept pept solver common)
set(allowed_app app uq inverse fidelity pept solver common)
set(allowed_fuzz fuzz uq inverse pept solver common)

file(STRINGS ${ROOT}/solver/public_headers.txt public_lines)
set(public_headers "")
foreach(line IN LISTS public_lines)
  string(REGEX REPLACE "#.*" "" line "${line}")
  string(STRIP "${line}" line)
  if(NOT line STREQUAL "")
    list(APPEND public_headers "${line}")
  endif()
endforeach()

# (folder, file) pairs to check.
set(checked "")
if(FIXTURES)
  foreach(folder IN LISTS folders)
    file(GLOB_RECURSE files ${FIXTURES}/${folder}/*.cpp ${FIXTURES}/${folder}/*.hpp)
    foreach(f IN LISTS files)
      list(APPEND checked "${folder}|${f}")
    endforeach()
  endforeach()
else()
  foreach(folder IN LISTS folders)
    file(GLOB_RECURSE files ${ROOT}/${folder}/*.cpp ${ROOT}/${folder}/*.hpp)
    foreach(f IN LISTS files)
      list(APPEND checked "${folder}|${f}")
    endforeach()
  endforeach()
endif()

set(violations 0)
set(arrows "")
foreach(entry IN LISTS checked)
  string(REPLACE "|" ";" parts "${entry}")
  list(GET parts 0 folder)
  list(GET parts 1 file)
  get_filename_component(dir ${file} DIRECTORY)
  file(STRINGS ${file} lines REGEX "^[ \t]*#[ \t]*include[ \t]*\"")
  file(STRINGS ${file} all_lines)
  foreach(line IN LISTS lines)
    string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]*\"([^\"]+)\".*" "\\1" inc "${line}")
    # The compiler's search order for a quoted include: the including file's folder, then the
    # include folders of the targets (the source root, solver/, inverse/, uq/).
    set(resolved "")
    foreach(base ${dir} ${ROOT} ${ROOT}/solver ${ROOT}/inverse ${ROOT}/uq)
      if(EXISTS ${base}/${inc} AND NOT IS_DIRECTORY ${base}/${inc})
        set(resolved ${base}/${inc})
        break()
      endif()
    endforeach()
    if(resolved STREQUAL "")
      continue()  # generated (build_info.hpp) or system header in quotes: not part of the tree
    endif()
    get_filename_component(resolved ${resolved} REALPATH)
    if(FIXTURES AND resolved MATCHES "^${FIXTURES}/")
      continue()  # a fixture's own header
    endif()
    file(RELATIVE_PATH rel ${ROOT} ${resolved})
    string(REGEX MATCH "^[^/]+" target_folder "${rel}")
    if(NOT target_folder IN_LIST folders)
      continue()
    endif()
    list(FIND all_lines "${line}" idx)
    math(EXPR lineno "${idx} + 1")
    file(RELATIVE_PATH shown ${ROOT} ${file})
    if(NOT target_folder IN_LIST allowed_${folder})
      string(REPLACE ";" ", " may "${allowed_${folder}}")
      message("layering: ${shown}:${lineno}: folder '${folder}' includes '${rel}' "
              "(folder '${folder}' may include: ${may})")
      math(EXPR violations "${violations} + 1")
      continue()
    endif()
    if(target_folder STREQUAL "solver" AND NOT folder STREQUAL "solver")
      string(REGEX REPLACE "^solver/" "" header "${rel}")
      if(NOT header IN_LIST public_headers)
        message("layering: ${shown}:${lineno}: folder '${folder}' includes solver-internal "
                "header '${header}' (the solver's public headers: solver/public_headers.txt)")
        math(EXPR violations "${violations} + 1")
        continue()
      endif()
    endif()
    if(NOT folder STREQUAL target_folder)
      list(APPEND arrows "${folder} -> ${target_folder}")
    endif()
  endforeach()
endforeach()

list(LENGTH checked n_files)
if(violations GREATER 0)
  message(FATAL_ERROR "layering: ${violations} include(s) break the rule (${n_files} files checked)")
endif()
list(REMOVE_DUPLICATES arrows)
list(SORT arrows)
string(REPLACE ";" ", " arrows_text "${arrows}")
message("layering: ${n_files} files, every include allowed; folder arrows: ${arrows_text}")
